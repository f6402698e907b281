/* Host sink of the vector programs: stdout. */
#include <stdio.h>

#include "vec_out.h"

void vec_write(const char *s) { (void)fputs(s, stdout); }
