/* The rig's side of protocol v1 in C: answer the hello, send states.
 *
 * A sketch of what a lab's firmware does, built on the header that
 * `tendonarm rig header SCENARIO > tendonarm_rig.h` writes:
 *
 *     gcc -std=c11 -Wall -Werror -I. firmware_sketch.c -o firmware_sketch
 *     ./firmware_sketch 47000 3      # listen on 127.0.0.1:47000, send 3 states
 *
 * It waits for the controller's hello, checks it (CRC, version, the arm),
 * answers welcome (or refuse, naming nothing: the controller names the
 * values), then sends N states whose joint encoder reads 0.1 * k rad, one per
 * command received. Sensors and motors are the lab's part.
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <time.h>

#include "tendonarm_rig.h"

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

int main(int argc, char **argv) {
    int port = argc > 1 ? atoi(argv[1]) : 47000;
    int n_states = argc > 2 ? atoi(argv[2]) : 3;
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in me = {0}, peer = {0};
    socklen_t plen = sizeof peer;
    me.sin_family = AF_INET;
    me.sin_port = htons((uint16_t)port);
    me.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || bind(fd, (struct sockaddr *)&me, sizeof me) != 0) return 1;
    printf("listening\n");
    fflush(stdout);

    tendonarm_hello_t hello;
    ssize_t n = recvfrom(fd, &hello, sizeof hello, 0, (struct sockaddr *)&peer, &plen);
    if (n < 0 || tendonarm_check(&hello, (size_t)n, sizeof hello, TENDONARM_TYPE_HELLO) != 0)
        return 2;
    int ok = hello.n_joints == TENDONARM_ARM_N_JOINTS &&
             hello.n_tendons == TENDONARM_ARM_N_TENDONS &&
             hello.period_ns == TENDONARM_ARM_PERIOD_NS && hello.arm_hash == TENDONARM_ARM_HASH;
    tendonarm_welcome_t w = {0};
    w.tau_limit = TENDONARM_ARM_TAU_LIMIT;
    w.n_joints = TENDONARM_ARM_N_JOINTS;
    w.n_tendons = TENDONARM_ARM_N_TENDONS;
    w.period_ns = TENDONARM_ARM_PERIOD_NS;
    w.channels = TENDONARM_CHANNEL_Q | TENDONARM_CHANNEL_THETA_M | TENDONARM_CHANNEL_TAU_EXT;
    w.arm_hash = TENDONARM_ARM_HASH;
    uint32_t seq = 0;
    tendonarm_seal(&w, sizeof w, ok ? TENDONARM_TYPE_WELCOME : TENDONARM_TYPE_REFUSE, seq++,
                   hello.seq, now_ns());
    sendto(fd, &w, sizeof w, 0, (struct sockaddr *)&peer, plen);
    if (!ok) return 3;

    tendonarm_command_t cmd = {0};
    for (int k = 0; k < n_states; k++) {
        tendonarm_state_t s = {0};
        s.q[0] = 0.1 * k;
        s.theta_m[0] = -0.5;
        s.status = TENDONARM_RIG_RUNNING;
        tendonarm_seal(&s, sizeof s, TENDONARM_TYPE_STATE, seq++, cmd.seq, now_ns());
        sendto(fd, &s, sizeof s, 0, (struct sockaddr *)&peer, plen);
        if (k + 1 == n_states) break;
        n = recv(fd, &cmd, sizeof cmd, 0);
        if (n < 0 || tendonarm_check(&cmd, (size_t)n, sizeof cmd, TENDONARM_TYPE_COMMAND) != 0)
            return 4;
    }
    return 0;
}
