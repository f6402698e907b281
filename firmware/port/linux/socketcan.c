/* SocketCAN raw socket with CAN FD for remnant-node. */
#define _GNU_SOURCE
#include "socketcan.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#define MAX_FILTERS 8

static int fail(char *msg, size_t msg_size, const char *bus, const char *what, int err)
{
    snprintf(msg, msg_size, "cannot open CAN bus '%s': %s%s", bus, what, strerror(err));
    return -err;
}

int rm_socketcan_open(const char *bus, const uint32_t *ids, size_t n_ids, char *msg,
                      size_t msg_size)
{
    struct can_filter filters[MAX_FILTERS];
    struct sockaddr_can addr;
    int on = 1;
    int fd;
    unsigned ifindex;

    if (n_ids > MAX_FILTERS) {
        return fail(msg, msg_size, bus, "too many filters: ", EINVAL);
    }
    /* Look the interface up first: a missing bus reads "No such device" even on a kernel
     * without CAN support. */
    ifindex = if_nametoindex(bus);
    if (ifindex == 0) {
        return fail(msg, msg_size, bus, "", errno == 0 ? ENODEV : errno);
    }
    fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        return fail(msg, msg_size, bus, "socket(PF_CAN): ", errno);
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) {
        int e = errno;
        close(fd);
        return fail(msg, msg_size, bus, "CAN FD not supported: ", e);
    }
    /* the kernel's count of frames dropped from our receive queue comes with every frame */
    if (setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) {
        int e = errno;
        close(fd);
        return fail(msg, msg_size, bus, "SO_RXQ_OVFL: ", e);
    }
    for (size_t i = 0; i < n_ids; i++) {
        filters[i].can_id = ids[i] & CAN_SFF_MASK;
        filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters,
                   (socklen_t)(n_ids * sizeof filters[0])) != 0) {
        int e = errno;
        close(fd);
        return fail(msg, msg_size, bus, "CAN_RAW_FILTER: ", e);
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        int e = errno;
        close(fd);
        return fail(msg, msg_size, bus, "", e);
    }
    return fd;
}

int rm_socketcan_send(int fd, const rm_can_frame_t *frame)
{
    struct canfd_frame f;
    size_t size;
    ssize_t n;

    if (frame->len > CANFD_MAX_DLEN) {
        return -EINVAL;
    }
    memset(&f, 0, sizeof f);
    f.can_id = frame->id & CAN_SFF_MASK;
    f.len = frame->len;
    memcpy(f.data, frame->data, frame->len);
    if (frame->fd || frame->len > CAN_MAX_DLEN) {
        f.flags = CANFD_BRS;
        size = CANFD_MTU;
    } else {
        size = CAN_MTU;
    }
    n = write(fd, &f, size);
    if (n < 0) {
        return -errno;
    }
    return (size_t)n == size ? 0 : -EIO;
}

int rm_socketcan_recv(int fd, rm_can_frame_t *frame, uint32_t *kernel_drops)
{
    for (;;) {
        struct canfd_frame f;
        union {
            char buf[CMSG_SPACE(sizeof(uint32_t))];
            struct cmsghdr align;
        } ctl;
        struct iovec iov = {.iov_base = &f, .iov_len = sizeof f};
        struct msghdr mh = {.msg_iov = &iov, .msg_iovlen = 1, .msg_control = ctl.buf,
                            .msg_controllen = sizeof ctl.buf};
        ssize_t n = recvmsg(fd, &mh, 0);
        for (struct cmsghdr *c = CMSG_FIRSTHDR(&mh); n >= 0 && c != NULL; c = CMSG_NXTHDR(&mh, c)) {
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL && kernel_drops != NULL) {
                memcpy(kernel_drops, CMSG_DATA(c), sizeof *kernel_drops);
            }
        }
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            return (errno == EAGAIN || errno == EWOULDBLOCK) ? 0 : -errno;
        }
        if ((size_t)n != CANFD_MTU && (size_t)n != CAN_MTU) {
            continue; /* not a CAN frame */
        }
        if ((f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0) {
            continue; /* the protocol has only 11-bit data frames */
        }
        frame->id = f.can_id & CAN_SFF_MASK;
        frame->len = f.len > CANFD_MAX_DLEN ? (uint8_t)CANFD_MAX_DLEN : f.len;
        frame->fd = (size_t)n == CANFD_MTU ? 1u : 0u;
        memcpy(frame->data, f.data, frame->len);
        return 1;
    }
}
