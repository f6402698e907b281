/* remnant-node --key-file: the 16-byte command key (AES-128) as 32 hex digits. */
#ifndef REMNANT_PORT_LINUX_KEYFILE_H
#define REMNANT_PORT_LINUX_KEYFILE_H

#include <stddef.h>
#include <stdint.h>

/* Reads path: 32 hex digits (upper or lower case), surrounding whitespace allowed, nothing else
 * (e.g. `openssl rand -hex 16 > node.key`; keep it readable by the node's user only). Returns
 * 0 with key filled, or -1 with a one-line reason in msg. */
int rm_keyfile_load(const char *path, uint8_t key[16], char *msg, size_t msg_size);

#endif
