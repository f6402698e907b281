/* SocketCAN raw socket with CAN FD for remnant-node. */
#ifndef REMNANT_PORT_LINUX_SOCKETCAN_H
#define REMNANT_PORT_LINUX_SOCKETCAN_H

#include <stddef.h>
#include <stdint.h>

#include "remnant/can/frame.h"

/* Opens a non-blocking CAN_RAW socket on bus with CAN FD frames enabled and kernel receive
 * filters for exactly the given 11-bit identifiers. Returns the fd, or -errno with a message
 * ("cannot open CAN bus 'vcan0': No such device") written to msg. */
int rm_socketcan_open(const char *bus, const uint32_t *ids, size_t n_ids, char *msg,
                      size_t msg_size);

/* Sends one frame (FD with BRS when len > 8 or fd is set). Returns 0, or -errno
 * (-EAGAIN/-ENOBUFS: try again later; the frame was not sent). */
int rm_socketcan_send(int fd, const rm_can_frame_t *frame);

/* Receives one frame. Returns 1 with *frame filled, 0 if nothing is pending, or -errno.
 * Frames that are not 11-bit data frames are skipped. *kernel_drops (if not NULL) gets the
 * kernel's running count of frames dropped from this socket's queue (SO_RXQ_OVFL, wraps) when
 * a frame carries it. */
int rm_socketcan_recv(int fd, rm_can_frame_t *frame, uint32_t *kernel_drops);

#endif
