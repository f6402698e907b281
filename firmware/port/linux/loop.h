/* The event loop of remnant-node: epoll over the CAN socket, a periodic timerfd (the control
 * tick), a one-shot retry timerfd (transmit back-off) and a signalfd (SIGTERM/SIGINT).
 *
 * The loop knows nothing of the protocol: it hands time (CLOCK_MONOTONIC, microseconds,
 * wrapping uint32) and frames to an application through rm_loop_app_t, and sends what the
 * application gives it. A frame the kernel refuses (EAGAIN, ENOBUFS: queue full) is kept and
 * sent again later (EPOLLOUT, or after a short back-off for ENOBUFS, which EPOLLOUT does not
 * signal); until it is gone the application is not asked for more, so no frame is lost.
 * Receive back-pressure: while the application cannot take a frame (rx_ready() == 0, its
 * answer queue is full) the loop stops reading the socket (EPOLLIN off) and only sends. */
#ifndef REMNANT_PORT_LINUX_LOOP_H
#define REMNANT_PORT_LINUX_LOOP_H

#include <stdint.h>

#include "remnant/can/frame.h"

typedef struct rm_loop_app {
    void *ctx;
    /* control tick, every tick_us */
    void (*tick)(void *ctx, uint32_t now_us);
    /* one received frame */
    void (*rx)(void *ctx, uint32_t now_us, const rm_can_frame_t *frame);
    /* 1 when the next received frame can be handled without losing its answers; 0 = leave
     * frames in the socket's receive buffer until poll_tx has made room (NULL: always 1) */
    int (*rx_ready)(void *ctx);
    /* next frame to send: 1 = *out filled, 0 = nothing to send */
    int (*poll_tx)(void *ctx, uint32_t now_us, rm_can_frame_t *out);
    /* the kernel dropped n received frames (its socket queue was full) */
    void (*rx_dropped)(void *ctx, uint32_t now_us, uint32_t n);
    /* SIGTERM/SIGINT: start the shutdown (ramp to 0 V) */
    void (*stop)(void *ctx, uint32_t now_us);
    /* after stop: 1 once it is safe to exit (everything at 0 V, nothing left to send) */
    int (*stopped)(void *ctx, uint32_t now_us);
} rm_loop_app_t;

typedef struct rm_loop_stats {
    uint64_t rx_frames;
    uint64_t tx_frames;
    uint64_t tx_retries;   /* sends refused with EAGAIN/ENOBUFS and retried later */
    uint64_t tx_errors;    /* other send errors (the frame is retried too) */
    uint64_t rx_deferred;  /* times receiving paused until the answers of earlier frames were sent */
    uint64_t ticks;
    uint64_t late_ticks;   /* timerfd expirations missed (overruns) */
    int stop_signal;       /* the signal that stopped the loop, 0 if none */
    int stop_timed_out;    /* 1 if the shutdown did not finish within the grace period */
} rm_loop_stats_t;

uint32_t rm_loop_now_us(void);

/* Runs until a stop signal and app->stopped() (or the grace period, 5 s, ran out).
 * Returns 0, or -errno on a fatal error (message written to err_msg). */
int rm_loop_run(int can_fd, uint32_t tick_us, const rm_loop_app_t *app, rm_loop_stats_t *stats,
                char *err_msg, unsigned long err_size);

#endif
