/* remnant port contract: one pass of a port's main loop (see remnant/port.h), the same for
 * every bare-metal or RTOS port, written once here on the rm_port_* functions it provides. */
#include "remnant/port.h"

/* Send until the glue has nothing more or the controller is full. */
static void send(rm_port_service_t *s, uint32_t now)
{
    for (;;) {
        if (!s->have_tx) {
            if (rm_can_poll_tx(s->glue, s->core, now, &s->tx) != 1) {
                return;
            }
            if (s->on_take != NULL) {
                s->on_take(&s->tx, now); /* e.g. local DACs follow the frame as it is taken */
            }
        }
        s->have_tx = 1;
        const int r = rm_port_can_send(&s->tx);
        if (r == RM_PORT_BUSY) {
            return; /* keep it: nothing more is taken from the core until it is sent */
        }
        if (r < 0) {
            rm_can_note_dropped(s->glue, 1U);
        }
        s->have_tx = 0;
    }
}

int rm_port_service(rm_port_service_t *s, uint32_t now)
{
    rm_can_frame_t rx;

    if (!s->stopping && rm_port_stop_requested()) {
        (void)rm_can_shutdown(s->glue, s->core, now);
        s->stopping = 1;
        s->stop_at = now;
    }
    rm_can_note_dropped(s->glue, rm_port_rx_lost());
    /* receive while the glue has room for the answers (else send first) */
    while (s->local_rx != NULL && rm_can_rx_ready(s->glue) && s->local_rx(now, &rx) == 1) {
        (void)rm_can_handle_frame(s->glue, s->core, now, rx.id, rx.data, rx.len);
    }
    while (rm_can_rx_ready(s->glue) && rm_port_can_receive(&rx) == 1) {
        (void)rm_can_handle_frame(s->glue, s->core, now, rx.id, rx.data, rx.len);
    }
    send(s, now);
    if (s->stopping && !s->have_tx && rm_can_stopped(s->glue)) {
        return RM_PORT_STOPPED;
    }
    if (s->stopping && (uint32_t)(now - s->stop_at) > s->stop_grace_us) {
        return RM_PORT_STOP_LATE;
    }
    return RM_PORT_RUNNING;
}

uint32_t rm_port_service_idle_us(const rm_port_service_t *s, uint32_t now)
{
    const uint32_t due = rm_core_next_due(s->core, now);
    return due < RM_PORT_MAX_POLL_US ? due : RM_PORT_MAX_POLL_US;
}
