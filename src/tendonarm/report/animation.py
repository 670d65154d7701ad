"""The report's arm animation: an inline SVG driven by a small JSON of frames and a little script.

:func:`animation_html` turns an :class:`~tendonarm.experiments._common.ArmMotion`
into one self-contained HTML fragment: the links, each tendon drawn along the
links it spans on the side it pulls (its tension as colour, blue at 0 to red at
``f_max``, and as width), the contact surface with the object behind it (or a
joint's contact angle), the contact force as an arrow at the end point, a
play/pause button and a time slider. No library, no file beside the page: the
frames are a JSON object in a ``<script type="application/json">``, the player a
few lines of plain JavaScript (``setInterval``, so it also runs under headless
Chromium's virtual time). A fragment stays below :data:`MAX_BYTES`.
"""

from __future__ import annotations

import html
import json
import math

import numpy as np

from tendonarm.experiments._common import ArmMotion

__all__ = ["MAX_BYTES", "animation_html", "motion_json"]

#: Largest fragment [bytes] an animation may take in the report.
MAX_BYTES = 200_000

_PLAYER = """
(function () {
  var root = document.getElementById("__ID__");
  var D = JSON.parse(root.querySelector("script.motion").textContent);
  var svg = root.querySelector("svg"), slider = root.querySelector("input");
  var button = root.querySelector("button"), label = root.querySelector(".anim-time");
  var links = svg.querySelectorAll(".link"), joints = svg.querySelectorAll(".joint");
  var tendons = svg.querySelectorAll(".tendon"), arrow = svg.querySelector(".force");
  var n = D.t.length, k = 0, timer = null;
  function colour(u) { return "hsl(" + (240 - 240 * u).toFixed(0) + ",80%,45%)"; }
  function draw(i) {
    var q = D.q[i], x = 0, y = 0, phi = 0, P = [[0, 0]], dir = [];
    for (var j = 0; j < D.length.length; j++) {
      phi += q[j]; dir.push([Math.cos(phi), Math.sin(phi)]);
      x += D.length[j] * Math.cos(phi); y += D.length[j] * Math.sin(phi); P.push([x, y]);
    }
    for (j = 0; j < links.length; j++) {
      links[j].setAttribute("x1", P[j][0]); links[j].setAttribute("y1", P[j][1]);
      links[j].setAttribute("x2", P[j + 1][0]); links[j].setAttribute("y2", P[j + 1][1]);
      joints[j].setAttribute("cx", P[j][0]); joints[j].setAttribute("cy", P[j][1]);
    }
    joints[links.length].setAttribute("cx", x); joints[links.length].setAttribute("cy", y);
    for (var m = 0; m < tendons.length; m++) {
      var r = D.routes[m], pts = [];
      for (var s = 0; s < r.length; s++) {
        var a = r[s], d = dir[a[0]], o = a[2];
        pts.push((P[a[0]][0] + a[1] * d[0] - o * d[1]).toFixed(4) + "," +
                 (P[a[0]][1] + a[1] * d[1] + o * d[0]).toFixed(4));
      }
      var u = Math.max(0, Math.min(1, D.f[i][m] / D.f_max));
      tendons[m].setAttribute("points", pts.join(" "));
      tendons[m].setAttribute("stroke", colour(u));
      tendons[m].setAttribute("stroke-width", (0.0015 + 0.005 * u).toFixed(4));
    }
    if (arrow) {
      var L = D.arrow_per_N * D.F[i];
      arrow.setAttribute("x1", x); arrow.setAttribute("y1", y);
      arrow.setAttribute("x2", x - L * D.normal[0]); arrow.setAttribute("y2", y - L * D.normal[1]);
      arrow.style.visibility = D.F[i] > 0.01 ? "visible" : "hidden";
    }
    slider.value = i;
    label.textContent = "t = " + D.t[i].toFixed(2) + " s, " + D.force_name + " = " +
      D.F[i].toFixed(2) + " " + D.force_unit;
  }
  function tick() { k = (k + 1) % n; draw(k); }
  button.addEventListener("click", function () {
    if (timer) { clearInterval(timer); timer = null; button.textContent = "play"; }
    else { timer = setInterval(tick, 1000 / D.fps); button.textContent = "pause"; }
  });
  slider.addEventListener("input", function () { k = +slider.value; draw(k); });
  draw(0);
})();
"""


def _routes(motion: ArmMotion) -> list[list[list[float]]]:
    """Each tendon as points (link, distance along it [m], offset from it [m])."""
    Jj = np.asarray(motion.Jj, dtype=float)
    M, N = Jj.shape
    routes = []
    for i in range(M):
        spans = [j for j in range(N) if Jj[i, j] != 0.0]
        last = max(spans)
        side = math.copysign(1.0, Jj[i, last])
        # tendons of the same last joint and side sit side by side
        rank = sum(
            1
            for k in range(i)
            if max(j for j in range(N) if Jj[k, j] != 0.0) == last
            and math.copysign(1.0, Jj[k, last]) == side
        )
        off = side * (0.008 + 0.006 * rank + 0.012 * (N - 1 - last))
        pts = []
        for j in range(last + 1):
            pts.append([j, 0.0, off])
            end = motion.length[j] if j < last else 0.35 * motion.length[j]
            pts.append([j, end, off])
        routes.append(pts)
    return routes


def motion_json(motion: ArmMotion, fps: float) -> str:
    """The frames of ``motion`` as the player reads them (rounded to what a picture shows).

    Parameters
    ----------
    motion : ArmMotion
    fps : float
        Frames per second of playback.

    Returns
    -------
    str
        JSON: t, q, f, F, the link lengths, the tendon routes, the surface normal.
    """
    normal = motion.surface[2:4] if motion.surface else (0.0, 0.0)
    data = {
        "t": np.round(motion.t, 3).tolist(),
        "q": np.round(motion.q, 4).tolist(),
        "f": np.round(motion.tension, 2).tolist(),
        "F": np.round(motion.force, 3).tolist(),
        "f_max": float(motion.f_max),
        "length": [float(v) for v in motion.length],
        "routes": _routes(motion),
        "normal": [float(v) for v in normal],
        "arrow_per_N": 0.025,
        "fps": float(fps),
        "force_name": motion.force_name,
        "force_unit": motion.force_unit,
    }
    return json.dumps(data, separators=(",", ":"))


def _scene(motion: ArmMotion, reach: float) -> str:
    """The static SVG elements: the surface and object, or a joint's contact ray."""
    if motion.surface is not None:
        px, py, nx, ny = motion.surface
        tx, ty = -ny, nx
        a, b = 2.0 * reach, 0.25 * reach
        corners = [
            (px + a * tx, py + a * ty),
            (px - a * tx, py - a * ty),
            (px - a * tx - b * nx, py - a * ty - b * ny),
            (px + a * tx - b * nx, py + a * ty - b * ny),
        ]
        pts = " ".join(f"{x:.4f},{y:.4f}" for x, y in corners)
        return (
            f'<polygon points="{pts}" fill="#d9c9a3" stroke="none"/>'
            f'<line x1="{corners[0][0]:.4f}" y1="{corners[0][1]:.4f}" x2="{corners[1][0]:.4f}" '
            f'y2="{corners[1][1]:.4f}" stroke="#7a5c1e" stroke-width="0.004"/>'
        )
    if motion.contact_angle is not None:
        _, angle = motion.contact_angle
        x, y = reach * math.cos(angle), reach * math.sin(angle)
        return (
            f'<line x1="0" y1="0" x2="{x:.4f}" y2="{y:.4f}" stroke="#7a5c1e" '
            'stroke-width="0.004" stroke-dasharray="0.02 0.01"/>'
        )
    return ""


def _what_contact(motion: ArmMotion) -> str:
    if motion.surface is not None:
        return "the object behind its surface, the contact force as the green arrow"
    if motion.contact_angle is not None:
        return (
            f"the contact angle of joint {int(motion.contact_angle[0]) + 1} dashed, "
            f"{html.escape(motion.force_name)} in the label"
        )
    return "no contact"


def animation_html(name: str, motion: ArmMotion, fps: float = 25.0) -> str:
    """The animation of ``motion`` as a self-contained HTML fragment (``<figure>``).

    Parameters
    ----------
    name : str
        Its id in the page (letters, digits, ``_``).
    motion : ArmMotion
    fps : float
        Playback frames per second.

    Returns
    -------
    str
        A ``<figure class="anim">`` with the SVG, the controls and the script.

    Raises
    ------
    ValueError
        If the fragment would exceed :data:`MAX_BYTES` (fewer frames are needed).
    """
    reach = float(sum(motion.length))
    v = 1.15 * reach
    n_links = len(motion.length)
    n_tendons = np.asarray(motion.Jj).shape[0]
    dom = html.escape(name)
    link = '<line class="link" stroke="#555" stroke-width="0.012" stroke-linecap="round"/>'
    body = [
        _scene(motion, reach),
        *[link] * n_links,
        *['<polyline class="tendon" fill="none" stroke-linejoin="round"/>'] * n_tendons,
        *['<circle class="joint" r="0.009" fill="#222"/>'] * (n_links + 1),
    ]
    if motion.surface is not None:
        body.append(
            '<line class="force" stroke="#0a7d2c" stroke-width="0.006" '
            f'marker-end="url(#{dom}-head)"/>'
        )
    marker = (
        f'<defs><marker id="{dom}-head" viewBox="0 0 10 10" refX="5" refY="5" markerWidth="4" '
        'markerHeight="4" orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" '
        'fill="#0a7d2c"/></marker></defs>'
    )
    svg = (
        f'<svg viewBox="{-v:.3f} {-v:.3f} {2 * v:.3f} {2 * v:.3f}" width="480" height="480" '
        'style="border:1px solid #e3e3e3;background:#fff">'
        f'{marker}<g transform="scale(1,-1)">{"".join(body)}</g></svg>'
    )
    data = motion_json(motion, fps).replace("</", "<\\/")
    out = (
        f'<figure class="anim" id="{dom}">{svg}'
        f'<div><button type="button">play</button> '
        f'<input type="range" min="0" max="{len(motion.t) - 1}" value="0" style="width:300px"> '
        '<span class="anim-time"></span></div>'
        f"<figcaption>{html.escape(motion.title)}: tendon tension as colour and width "
        f"(blue 0 N to red {motion.f_max:.1f} N), {_what_contact(motion)}.</figcaption>"
        f'<script type="application/json" class="motion">{data}</script>'
        f"<script>{_PLAYER.replace('__ID__', dom)}</script></figure>"
    )
    size = len(out.encode("utf-8"))
    if size > MAX_BYTES:
        raise ValueError(
            f"the animation {name} takes {size} bytes, above {MAX_BYTES}: give it fewer frames"
        )
    return out
