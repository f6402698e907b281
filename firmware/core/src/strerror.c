/* remnant core: rm_core_strerror (error.h), the schema's text of the wire error code. */
#include "remnant/error.h"
#include "remnant_wire.h"

const char *rm_core_strerror(int err)
{
    const int code = err > 0 ? -err : err; /* the wire carries them negated */
    return code == 0 ? "no error" : rm_wire_error_text(code);
}
