#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include "support.h"
static void t0(void **s){(void)s;}
int main(void){const struct CMUnitTest tests[]={cmocka_unit_test(t0)};return cmocka_run_group_tests(tests,NULL,NULL);}
