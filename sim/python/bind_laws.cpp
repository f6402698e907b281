// Python bindings of the update laws (sim/include/remnant/sim/laws.hpp). Filled in with the laws.
#include <nanobind/nanobind.h>

namespace nb = nanobind;

void bind_laws(nb::module_ &m) { (void)m; }
