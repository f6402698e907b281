/* remnant-node --state FILE (state.h). */
#define _GNU_SOURCE
#include "state.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "remnant_wire.h"

typedef struct param_name {
    const char *name;
    uint8_t id, scope, readonly;
} param_name_t;

#define PARAM_ROW(NAME, id_, scope_, mn, mx, dflt, ro_) {#NAME, (uint8_t)(id_), (uint8_t)(scope_), (uint8_t)(ro_)},
static const param_name_t params[] = {RM_WIRE_PARAMS(PARAM_ROW)};
#define NPARAMS (sizeof params / sizeof params[0])

#define STATE_BYTES ((size_t)RM_MAX_CHANNELS * 512U + 4096U)
static char g_text[STATE_BYTES]; /* formatting buffer (large: static, one node per process) */
static uint64_t g_saved_hash;    /* FNV-1a of the text last written (0: none yet) */

/* appends to buf at *len; 0, or -1 when it does not fit */
static int put(char *buf, size_t cap, size_t *len, const char *fmt, ...) __attribute__((format(printf, 4, 5)));
static int put(char *buf, size_t cap, size_t *len, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const int k = vsnprintf(buf + *len, cap - *len, fmt, ap);
    va_end(ap);
    if (k < 0 || (size_t)k >= cap - *len) {
        return -1;
    }
    *len += (size_t)k;
    return 0;
}

long rm_state_format(const rm_node_t *n, char *buf, size_t cap)
{
    size_t len = 0;
    int32_t v = 0;
    int bad = put(buf, cap, &len, "remnant-state 1 channels %u\nfreshness %lu\n", (unsigned)n->core.cfg.channels,
                  (unsigned long)rm_can_freshness(&n->glue));
    for (size_t k = 0; k < NPARAMS && !bad; k++) {
        if (params[k].scope == RM_WIRE_PARAM_SCOPE_NODE && !params[k].readonly &&
            rm_core_get_param(&n->core, params[k].id, 0, &v) == 0) {
            bad = put(buf, cap, &len, "node %s %ld\n", params[k].name, (long)v);
        }
    }
    for (uint16_t i = 0; i < n->core.cfg.channels && !bad; i++) {
        rm_channel_status_t st;
        (void)rm_core_channel_status(&n->core, i, &st);
        bad = put(buf, cap, &len, "ch %u engaged %d law %u target %ld", (unsigned)i, rm_core_engaged(&n->core, i),
                  (unsigned)n->core.ch[i].law, (long)n->core.ch[i].target);
        for (size_t k = 0; k < NPARAMS && !bad; k++) {
            if (params[k].scope == RM_WIRE_PARAM_SCOPE_CHANNEL && !params[k].readonly &&
                rm_core_get_param(&n->core, params[k].id, i, &v) == 0) {
                bad = put(buf, cap, &len, " %s %ld", params[k].name, (long)v);
            }
        }
        bad = bad || put(buf, cap, &len, "\n");
    }
    return bad ? -1 : (long)len;
}

static const param_name_t *find(const char *name)
{
    for (size_t k = 0; k < NPARAMS; k++) {
        if (strcmp(params[k].name, name) == 0) {
            return &params[k];
        }
    }
    return NULL;
}

static int num(const char *s, long lo, long hi, long *out)
{
    char *end = NULL;
    errno = 0;
    const long v = s != NULL ? strtol(s, &end, 10) : 0;
    if (s == NULL || errno != 0 || end == s || *end != '\0' || v < lo || v > hi) {
        return -1;
    }
    *out = v;
    return 0;
}

/* SET_PARAM of one parameter (channel first, count 1 / node): the core's checks */
static int set_param(rm_node_t *n, const param_name_t *p, uint16_t ch, long v)
{
    const rm_command_t c = {.opcode = RM_OP_SET_PARAM, .channel_first = ch, .channel_count = 1,
                            .param_id = p->id, .value = (int32_t)v};
    return rm_core_command(&n->core, &c);
}

/* one "ch ..." line (tokens after "ch"); *engaged set */
static int apply_channel(rm_node_t *n, char **save, int *engaged, uint16_t *chan, char *msg, size_t msg_size)
{
    long i = 0, v = 0;
    if (num(strtok_r(NULL, " \n", save), 0, (long)n->core.cfg.channels - 1, &i) != 0) {
        snprintf(msg, msg_size, "bad channel number");
        return -1;
    }
    *chan = (uint16_t)i;
    for (char *key = strtok_r(NULL, " \n", save); key != NULL; key = strtok_r(NULL, " \n", save)) {
        if (num(strtok_r(NULL, " \n", save), INT32_MIN, INT32_MAX, &v) != 0) {
            snprintf(msg, msg_size, "channel %ld: %s without a number", i, key);
            return -1;
        }
        int r;
        if (strcmp(key, "engaged") == 0) {
            *engaged = v != 0;
            r = 0;
        } else if (strcmp(key, "law") == 0) {
            const rm_command_t c = {.opcode = RM_OP_SELECT_LAW, .channel_first = (uint16_t)i, .channel_count = 1,
                                    .law = (uint8_t)(v < 0 || v > 255 ? 255 : v)};
            r = rm_core_command(&n->core, &c);
        } else if (strcmp(key, "target") == 0) {
            const rm_target_t t = {(uint16_t)i, (int32_t)v};
            r = rm_core_set_targets(&n->core, &t, 1);
        } else {
            const param_name_t *p = find(key);
            r = p != NULL && p->scope == RM_WIRE_PARAM_SCOPE_CHANNEL && !p->readonly ? set_param(n, p, (uint16_t)i, v)
                                                                                      : -RM_ERR_BAD_PARAM;
        }
        if (r < 0) {
            snprintf(msg, msg_size, "channel %ld: %s %ld refused: %s", i, key, v, rm_core_strerror(r));
            return -1;
        }
    }
    return 0;
}

int rm_state_apply(rm_node_t *n, char *text, char *msg, size_t msg_size)
{
    char *save_line = NULL;
    unsigned lineno = 0;
    uint32_t engaged[(RM_MAX_CHANNELS + 31) / 32] = {0};
    for (char *line = strtok_r(text, "\n", &save_line); line != NULL; line = strtok_r(NULL, "\n", &save_line)) {
        char *save = NULL;
        char err[160] = "";
        lineno++;
        const char *kind = strtok_r(line, " ", &save);
        long v = 0;
        int r = 0;
        if (kind == NULL || kind[0] == '#') {
            continue;
        }
        if (lineno == 1) {
            if (strcmp(kind, "remnant-state") != 0 || num(strtok_r(NULL, " ", &save), 1, 1, &v) != 0) {
                snprintf(msg, msg_size, "not a remnant-state 1 file");
                return -1;
            }
            const char *w = strtok_r(NULL, " ", &save);
            if (w == NULL || strcmp(w, "channels") != 0 ||
                num(strtok_r(NULL, " ", &save), n->core.cfg.channels, n->core.cfg.channels, &v) != 0) {
                snprintf(msg, msg_size, "written for another channel count (this node has %u)",
                         (unsigned)n->core.cfg.channels);
                return -1;
            }
        } else if (strcmp(kind, "freshness") == 0) {
            r = num(strtok_r(NULL, " ", &save), 0, (long)UINT32_MAX, &v);
            if (r == 0) {
                rm_can_restore_freshness(&n->glue, (uint32_t)v);
            }
            snprintf(err, sizeof err, "bad freshness");
        } else if (strcmp(kind, "node") == 0) {
            const char *name = strtok_r(NULL, " ", &save);
            const param_name_t *p = name != NULL ? find(name) : NULL;
            r = p == NULL || p->scope != RM_WIRE_PARAM_SCOPE_NODE || p->readonly ||
                        num(strtok_r(NULL, " ", &save), INT32_MIN, INT32_MAX, &v) != 0
                    ? -RM_ERR_BAD_PARAM
                    : set_param(n, p, 0, v);
            snprintf(err, sizeof err, "node parameter %s refused: %s", name != NULL ? name : "?", rm_core_strerror(r));
        } else if (strcmp(kind, "ch") == 0) {
            int e = 0;
            uint16_t ch = 0;
            r = apply_channel(n, &save, &e, &ch, err, sizeof err);
            if (r == 0 && e) {
                engaged[ch >> 5] |= (uint32_t)1U << (ch & 31U);
            }
        } else {
            r = -1;
            snprintf(err, sizeof err, "unknown item '%s'", kind);
        }
        if (r < 0) {
            snprintf(msg, msg_size, "line %u: %s", lineno, err);
            return -1;
        }
    }
    if (lineno == 0) {
        snprintf(msg, msg_size, "empty");
        return -1;
    }
    for (uint16_t i = 0; i < n->core.cfg.channels; i++) {
        if ((engaged[i >> 5] >> (i & 31U)) & 1U) {
            (void)rm_core_restore(&n->core, i); /* verify by a reading; re-engage only outside tol */
        }
    }
    return 0;
}

static uint64_t fnv1a(const char *s, size_t n)
{
    uint64_t h = 1469598103934665603ULL;
    for (size_t i = 0; i < n; i++) {
        h = (h ^ (unsigned char)s[i]) * 1099511628211ULL;
    }
    return h | 1U; /* never 0 (0 = nothing written yet) */
}

int rm_state_load(const char *path, rm_node_t *n, int *found, char *msg, size_t msg_size)
{
    char why[200];
    *found = 0;
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        if (errno == ENOENT) {
            return 0; /* the first run: written once something is configured */
        }
        snprintf(msg, msg_size, "cannot read state file '%s': %s", path, strerror(errno));
        return -1;
    }
    const size_t len = fread(g_text, 1, sizeof g_text - 1U, f);
    const int too_long = !feof(f);
    fclose(f);
    if (too_long) {
        snprintf(msg, msg_size, "state file '%s': longer than %zu bytes", path, sizeof g_text - 1U);
        return -1;
    }
    g_text[len] = '\0';
    g_saved_hash = fnv1a(g_text, len);
    if (rm_state_apply(n, g_text, why, sizeof why) != 0) {
        snprintf(msg, msg_size, "state file '%s': %s", path, why);
        return -1;
    }
    *found = 1;
    return 0;
}

int rm_state_save(const char *path, const rm_node_t *n, char *msg, size_t msg_size)
{
    char tmp[4096];
    const long len = rm_state_format(n, g_text, sizeof g_text);
    if (len < 0) {
        snprintf(msg, msg_size, "state too large to write");
        return -1;
    }
    const uint64_t h = fnv1a(g_text, (size_t)len);
    if (h == g_saved_hash) {
        return 0;
    }
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) {
        snprintf(msg, msg_size, "state file path too long");
        return -1;
    }
    const int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) {
        snprintf(msg, msg_size, "cannot write state file '%s': %s", tmp, strerror(errno));
        return -1;
    }
    size_t done = 0;
    while (done < (size_t)len) {
        const ssize_t k = write(fd, g_text + done, (size_t)len - done);
        if (k < 0 && errno == EINTR) {
            continue;
        }
        if (k <= 0) {
            snprintf(msg, msg_size, "cannot write state file '%s': %s", tmp, strerror(errno));
            close(fd);
            unlink(tmp);
            return -1;
        }
        done += (size_t)k;
    }
    /* durable before it replaces the old one: a crash leaves the old or the new file, whole */
    const int synced = fsync(fd) == 0;
    const int closed = close(fd) == 0;
    if (!synced || !closed || rename(tmp, path) != 0) {
        snprintf(msg, msg_size, "cannot replace state file '%s': %s", path, strerror(errno));
        unlink(tmp);
        return -1;
    }
    g_saved_hash = h;
    return 1;
}
