// remnant._sim: the simulated plant for Python. One binding file per concept.
#include "bind_common.hpp"

NB_MODULE(_sim, m) {
    m.doc() =
        "Simulated hysteretic deformable-mirror plant (C++): Preisach operators on an n x n grid "
        "over [-a_max, a_max]^2 (volts), weights, remnant curves, a multi-channel batch plant, FORC "
        "identification and the update laws. Outputs are in normalized units (a plant whose weights "
        "sum to 1 has outputs in [-1, 1]).";
    bind_weights(m);
    bind_operators(m);
    bind_batch_plant(m);
    bind_identification(m);
    bind_laws(m);
}
