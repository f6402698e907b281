// The multi-channel batch plant.
#include <cmath>
#include <memory>

#include "bind_common.hpp"
#include "remnant/sim/batch_plant.hpp"

using namespace remnant::sim;
using namespace remnant::sim::py;

namespace {

std::vector<int32_t> channel_indices(const IndexArray &channels) {
    std::vector<int32_t> out(channels.size());
    for (size_t k = 0; k < channels.size(); ++k) {
        const int64_t c = channels.data()[k];
        if (c < 0 || c > INT32_MAX) throw std::invalid_argument("channel " + std::to_string(c) + " is out of range");
        out[k] = static_cast<int32_t>(c);
    }
    return out;
}

// One (n, n) matrix, a list / tuple of them or an (m, n, n) array -> shared Everett tables.
std::vector<EverettPtr> tables_from(nb::handle weights) {
    auto table = [](nb::handle w) {
        WeightMatrix W;
        if (!nb::try_cast(w, W)) throw std::invalid_argument("weights must be (n, n) float arrays");
        return make_everett(W);
    };
    std::vector<EverettPtr> tables;
    const bool stacked = nb::hasattr(weights, "ndim") && nb::cast<int>(weights.attr("ndim")) == 3;
    if (stacked || nb::isinstance<nb::list>(weights) || nb::isinstance<nb::tuple>(weights)) {
        for (nb::handle w : weights) tables.push_back(table(w));
    } else {
        tables.push_back(table(weights));
    }
    return tables;
}

// None -> empty (the default), else one entry per channel.
template <class T>
std::vector<T> optional_vector(nb::handle h, const char *what) {
    if (h.is_none()) return {};
    if constexpr (std::is_same_v<T, double>) {
        const DoubleArray a = as_doubles(h, what);
        return std::vector<T>(a.data(), a.data() + a.size());
    } else {
        const IndexArray a = as_indices(h, what);
        return std::vector<T>(a.data(), a.data() + a.size());
    }
}

}  // namespace

void bind_batch_plant(nb::module_ &m) {
    nb::class_<BatchPlant>(m, "BatchPlant",
                           "C channels of the plant, each a fast Preisach operator with its own interface; weights\n"
                           "from a small list of shared Everett tables, per-channel output gain and offset, optional\n"
                           "Gaussian sensor noise and 4-neighbour coupling of the drive voltages on rows x cols.")
        .def(
            "__init__",
            [](BatchPlant *self, int channels, nb::handle weights, nb::handle table_index, nb::handle gain,
               nb::handle offset, double a_max,
               const std::string &thresholds, double noise_sigma, uint64_t seed, double coupling, int rows, int cols) {
                BatchPlantConfig cfg;
                cfg.channels = channels;
                cfg.tables = tables_from(weights);
                for (int64_t t : optional_vector<int64_t>(table_index, "table_index")) {
                    if (t < INT32_MIN || t > INT32_MAX) throw std::invalid_argument("table_index out of range");
                    cfg.table_index.push_back(static_cast<int>(t));
                }
                cfg.gain = optional_vector<double>(gain, "gain");
                cfg.offset = optional_vector<double>(offset, "offset");
                cfg.a_max = a_max;
                cfg.placement = parse_thresholds(thresholds);
                cfg.noise_sigma = noise_sigma;
                cfg.seed = seed;
                cfg.coupling = coupling;
                cfg.rows = rows;
                cfg.cols = cols;
                new (self) BatchPlant(cfg);
            },
            nb::kw_only(), nb::arg("channels"), nb::arg("weights"), nb::arg("table_index") = nb::none(),
            nb::arg("gain") = nb::none(), nb::arg("offset") = nb::none(), nb::arg("a_max"),
            nb::arg("thresholds") = "centres", nb::arg("noise_sigma") = 0.0, nb::arg("seed") = 0,
            nb::arg("coupling") = 0.0, nb::arg("rows") = 0, nb::arg("cols") = 0,
            "Keyword arguments: channels (>= 1); weights: one (n, n) float64 matrix or a list of them\n"
            "(each becomes one shared Everett table); table_index: int per channel (default all 0);\n"
            "gain, offset: float per channel (default 1, 0; output = gain * preisach + offset);\n"
            "a_max (V); thresholds 'centres' | 'nodes'; noise_sigma (normalized units) and seed of the\n"
            "sensor noise; coupling: fraction of each 4-neighbour's drive voltage a channel sees;\n"
            "rows x cols layout (channel = r * cols + c; default 1 x channels). All channels start in\n"
            "negative saturation at 0 V.")
        .def_prop_ro("channels", &BatchPlant::channels, "Number of channels.")
        .def_prop_ro("n", [](const BatchPlant &p) { return p.grid().n(); }, "Grid size of every channel.")
        .def_prop_ro("a_max", [](const BatchPlant &p) { return p.grid().a_max(); }, "Half-range (V).")
        .def(
            "apply",
            [](BatchPlant &p, const ArrayLike &channels_like, const ArrayLike &volts_like) {
                const IndexArray channels = as_indices(channels_like, "channels");
                const DoubleArray volts = as_doubles(volts_like, "volts");
                if (channels.size() != volts.size())
                    throw std::invalid_argument("apply: " + std::to_string(channels.size()) + " channels but " +
                                                std::to_string(volts.size()) + " voltages");
                const std::vector<int32_t> ch = channel_indices(channels);
                p.apply(ch.data(), volts.data(), ch.size());
            },
            nb::arg("channels"), nb::arg("volts"),
            "One batch of simultaneous ramp segments: channel channels[k] ramps linearly to volts[k] (V).\n"
            "A channel may appear once per batch. With coupling every effective input stays monotone\n"
            "during the batch, so applying the end values is exact. Raises ValueError on bad input,\n"
            "changing nothing.")
        .def(
            "measure",
            [](BatchPlant &p, const ArrayLike &channels_like) {
                const std::vector<int32_t> ch = channel_indices(as_indices(channels_like, "channels"));
                std::vector<double> y(ch.size());
                p.measure(ch.data(), ch.size(), y.data());
                return to_numpy(std::move(y));
            },
            nb::arg("channels"),
            "Outputs of the channels plus seeded Gaussian sensor noise (float64 array, normalized units).")
        .def(
            "outputs",
            [](const BatchPlant &p) {
                std::vector<double> y(p.channels());
                for (int c = 0; c < p.channels(); ++c) y[c] = p.output(c);
                return to_numpy(std::move(y));
            },
            "True (noise-free) outputs of every channel.")
        .def("voltages", [](const BatchPlant &p) { return to_numpy(std::vector<double>(p.voltages())); },
             "Current drive voltage of every channel (V).")
        .def("set_random_interfaces", &BatchPlant::set_random_interfaces, nb::arg("seed"), nb::arg("depth"),
             "Each channel: its own seeded random history (see FastPreisach.set_random_interface); voltages to 0.")
        .def("set_negative_saturation", &BatchPlant::set_negative_saturation, "Every channel saturated negative, 0 V.")
        .def("remnant", &BatchPlant::remnant, nb::arg("channel"), nb::arg("A"), nb::arg("reset_sign") = -1,
             "The channel's remnant curve (with its gain and offset, neighbours at 0 V); state unchanged.")
        .def("channel_operator", [](const BatchPlant &p, int ch) { return FastPreisach(p.channel(ch)); },
             nb::arg("channel"), "A copy of the channel's operator (shares the Everett table).");
}
