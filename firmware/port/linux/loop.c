/* The event loop of remnant-node (see loop.h). */
#define _GNU_SOURCE
#include "loop.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/epoll.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "socketcan.h"

#define RETRY_NS 200000L            /* ENOBUFS back-off: 200 us */
#define STOP_GRACE_US 5000000U      /* give up the ramp-down after 5 s */
#define MAX_RX_PER_WAKE 256         /* bound the work per wake-up so ticks are not starved */
#define MAX_TX_PER_WAKE 512

enum { EV_CAN = 1, EV_TICK, EV_RETRY, EV_SIGNAL };

uint32_t rm_loop_now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000000ULL + (uint64_t)ts.tv_nsec / 1000ULL);
}

typedef struct loop {
    int ep, can, tick, retry, sig;
    int want_out;        /* EPOLLOUT armed */
    int rx_off;          /* EPOLLIN off: receive back-pressure */
    int retry_armed;
    int have_pending;
    rm_can_frame_t pending;
    uint32_t kernel_drops; /* the kernel's drop count last seen (SO_RXQ_OVFL) */
    const rm_loop_app_t *app;
    rm_loop_stats_t *st;
} loop_t;

static int app_rx_ready(const loop_t *l)
{
    return l->app->rx_ready == NULL || l->app->rx_ready(l->app->ctx);
}

static int update_can_events(loop_t *l, int want_out, int rx_off)
{
    struct epoll_event ev;
    if (l->want_out == want_out && l->rx_off == rx_off) {
        return 0;
    }
    memset(&ev, 0, sizeof ev);
    ev.events = (rx_off ? 0U : (uint32_t)EPOLLIN) | (want_out ? (uint32_t)EPOLLOUT : 0U);
    ev.data.u32 = EV_CAN;
    if (epoll_ctl(l->ep, EPOLL_CTL_MOD, l->can, &ev) != 0) {
        return -errno;
    }
    l->want_out = want_out;
    l->rx_off = rx_off;
    return 0;
}

/* EPOLLOUT as asked; EPOLLIN only while the application can take a frame. */
static int set_can_events(loop_t *l, int want_out)
{
    return update_can_events(l, want_out, !app_rx_ready(l));
}

static void arm_retry(loop_t *l)
{
    struct itimerspec its;
    if (l->retry_armed) {
        return;
    }
    memset(&its, 0, sizeof its);
    its.it_value.tv_nsec = RETRY_NS;
    if (timerfd_settime(l->retry, 0, &its, NULL) == 0) {
        l->retry_armed = 1;
    }
}

/* Send the pending frame, then whatever the application has, until the kernel refuses one. */
static int flush_tx(loop_t *l, uint32_t now)
{
    for (int n = 0; n < MAX_TX_PER_WAKE; n++) {
        if (!l->have_pending) {
            if (l->app->poll_tx(l->app->ctx, now, &l->pending) != 1) {
                return set_can_events(l, 0);
            }
            l->have_pending = 1;
        }
        int r = rm_socketcan_send(l->can, &l->pending);
        if (r == 0) {
            l->have_pending = 0;
            l->st->tx_frames++;
            continue;
        }
        if (r == -EINTR) {
            continue;
        }
        if (r == -EAGAIN || r == -EWOULDBLOCK) {
            l->st->tx_retries++;
            return set_can_events(l, 1); /* socket buffer full: EPOLLOUT says when */
        }
        if (r == -ENOBUFS) {
            l->st->tx_retries++;
            arm_retry(l); /* device queue full: EPOLLOUT would fire at once, back off */
            return set_can_events(l, 0);
        }
        if (r == -ENODEV || r == -EBADF || r == -ENXIO) {
            return r; /* the bus went away */
        }
        l->st->tx_errors++; /* e.g. ENETDOWN: keep the frame, try again after a back-off */
        arm_retry(l);
        return set_can_events(l, 0);
    }
    return set_can_events(l, 1); /* more to do: come back through EPOLLOUT */
}

static int add_fd(int ep, int fd, uint32_t tag, uint32_t events)
{
    struct epoll_event ev;
    memset(&ev, 0, sizeof ev);
    ev.events = events;
    ev.data.u32 = tag;
    return epoll_ctl(ep, EPOLL_CTL_ADD, fd, &ev) == 0 ? 0 : -errno;
}

static int fail(char *msg, unsigned long size, const char *what, int err)
{
    snprintf(msg, size, "%s: %s", what, strerror(err));
    return -err;
}

static void close_all(loop_t *l)
{
    if (l->ep >= 0) close(l->ep);
    if (l->tick >= 0) close(l->tick);
    if (l->retry >= 0) close(l->retry);
    if (l->sig >= 0) close(l->sig);
}

int rm_loop_run(int can_fd, uint32_t tick_us, const rm_loop_app_t *app, rm_loop_stats_t *stats,
                char *err_msg, unsigned long err_size)
{
    loop_t l;
    sigset_t mask;
    struct itimerspec its;
    int stopping = 0;
    uint32_t stop_at = 0;
    int rc = 0;

    memset(&l, 0, sizeof l);
    memset(stats, 0, sizeof *stats);
    l.ep = l.tick = l.retry = l.sig = -1;
    l.can = can_fd;
    l.app = app;
    l.st = stats;

    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    if (sigprocmask(SIG_BLOCK, &mask, NULL) != 0) {
        return fail(err_msg, err_size, "sigprocmask", errno);
    }
    l.sig = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    l.ep = epoll_create1(EPOLL_CLOEXEC);
    l.tick = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    l.retry = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (l.sig < 0 || l.ep < 0 || l.tick < 0 || l.retry < 0) {
        rc = fail(err_msg, err_size, "event loop set-up", errno);
        close_all(&l);
        return rc;
    }
    memset(&its, 0, sizeof its);
    its.it_interval.tv_sec = (time_t)(tick_us / 1000000U);
    its.it_interval.tv_nsec = (long)(tick_us % 1000000U) * 1000L;
    its.it_value = its.it_interval;
    if (timerfd_settime(l.tick, 0, &its, NULL) != 0 ||
        (rc = add_fd(l.ep, l.can, EV_CAN, EPOLLIN)) != 0 ||
        (rc = add_fd(l.ep, l.tick, EV_TICK, EPOLLIN)) != 0 ||
        (rc = add_fd(l.ep, l.retry, EV_RETRY, EPOLLIN)) != 0 ||
        (rc = add_fd(l.ep, l.sig, EV_SIGNAL, EPOLLIN)) != 0) {
        rc = fail(err_msg, err_size, "event loop set-up", rc != 0 ? -rc : errno);
        close_all(&l);
        return rc;
    }

    /* first tick at once: the application starts sending (heartbeat) without waiting */
    app->tick(app->ctx, rm_loop_now_us());
    rc = flush_tx(&l, rm_loop_now_us());

    while (rc == 0) {
        struct epoll_event evs[8];
        int n = epoll_wait(l.ep, evs, 8, stopping ? 100 : -1);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            rc = fail(err_msg, err_size, "epoll_wait", errno);
            break;
        }
        uint32_t now = rm_loop_now_us();
        for (int i = 0; i < n && rc == 0; i++) {
            uint64_t count;
            switch (evs[i].data.u32) {
            case EV_CAN:
                if (evs[i].events & (EPOLLERR | EPOLLHUP)) {
                    int e = 0;
                    socklen_t el = sizeof e;
                    getsockopt(l.can, SOL_SOCKET, SO_ERROR, &e, &el);
                    if (e == ENODEV || (evs[i].events & EPOLLHUP)) {
                        rc = fail(err_msg, err_size, "CAN bus", e != 0 ? e : ENODEV);
                        break;
                    }
                }
                if (evs[i].events & EPOLLIN) {
                    for (int k = 0; k < MAX_RX_PER_WAKE; k++) {
                        rm_can_frame_t f;
                        if (!app_rx_ready(&l)) {
                            stats->rx_deferred++; /* answers first: flush_tx below makes room */
                            break;
                        }
                        uint32_t drops = l.kernel_drops;
                        int r = rm_socketcan_recv(l.can, &f, &drops);
                        if (drops != l.kernel_drops) {
                            app->rx_dropped(app->ctx, now, drops - l.kernel_drops);
                            l.kernel_drops = drops;
                        }
                        if (r == 0) {
                            break;
                        }
                        if (r < 0) {
                            if (r == -ENETDOWN) {
                                break; /* interface down: frames will come back with it */
                            }
                            rc = fail(err_msg, err_size, "CAN receive", -r);
                            break;
                        }
                        stats->rx_frames++;
                        app->rx(app->ctx, now, &f);
                    }
                }
                break;
            case EV_TICK:
                if (read(l.tick, &count, sizeof count) == (ssize_t)sizeof count && count > 0) {
                    stats->ticks++;
                    stats->late_ticks += count - 1U;
                    app->tick(app->ctx, now);
                }
                break;
            case EV_RETRY:
                if (read(l.retry, &count, sizeof count) < 0) {
                    count = 0;
                }
                l.retry_armed = 0;
                break;
            case EV_SIGNAL: {
                struct signalfd_siginfo si;
                while (read(l.sig, &si, sizeof si) == (ssize_t)sizeof si) {
                    if (!stopping) {
                        stopping = 1;
                        stop_at = now;
                        stats->stop_signal = (int)si.ssi_signo;
                        app->stop(app->ctx, now);
                    }
                }
                break;
            }
            default:
                break;
            }
        }
        if (rc != 0) {
            break;
        }
        if (!l.retry_armed) {
            rc = flush_tx(&l, now);
            if (rc != 0) {
                rc = fail(err_msg, err_size, "CAN send", -rc);
                break;
            }
        } else if ((rc = set_can_events(&l, l.want_out)) != 0) {
            rc = fail(err_msg, err_size, "epoll_ctl", -rc); /* receiving paused until the retry */
            break;
        }
        if (stopping) {
            if (!l.have_pending && app->stopped(app->ctx, now)) {
                break;
            }
            if ((uint32_t)(now - stop_at) > STOP_GRACE_US) {
                stats->stop_timed_out = 1;
                break;
            }
        }
    }
    close_all(&l);
    return rc;
}
