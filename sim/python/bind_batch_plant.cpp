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
            "negative saturation at 0 V. Driven by apply() (simultaneous batches) or by schedule() +\n"
            "advance() (ramps in time); the two do not mix while timed ramps are pending.")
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
        .def(
            "schedule",
            [](BatchPlant &p, const ArrayLike &channels_like, const ArrayLike &volts_like, const ArrayLike &slews_like,
               nb::handle measure_like, double t) {
                const std::vector<int32_t> ch = channel_indices(as_indices(channels_like, "channels"));
                const DoubleArray volts = as_doubles(volts_like, "volts");
                const DoubleArray slews = as_doubles(slews_like, "slews");
                std::vector<uint8_t> measure(ch.size(), 0);
                if (!measure_like.is_none()) {
                    const IndexArray m = as_indices(measure_like, "measure");
                    if (m.size() != ch.size())
                        throw std::invalid_argument("schedule: measure has " + std::to_string(m.size()) +
                                                    " entries for " + std::to_string(ch.size()) + " channels");
                    for (size_t k = 0; k < ch.size(); ++k) measure[k] = m.data()[k] != 0;
                }
                if (volts.size() != ch.size() || slews.size() != ch.size())
                    throw std::invalid_argument("schedule: " + std::to_string(ch.size()) + " channels, " +
                                                std::to_string(volts.size()) + " voltages, " +
                                                std::to_string(slews.size()) + " slews");
                std::vector<double> end(ch.size());
                std::vector<int64_t> tickets(ch.size());
                p.schedule(ch.data(), volts.data(), slews.data(), measure.data(), ch.size(), t, end.data(),
                           tickets.data());
                return nb::make_tuple(to_numpy(std::move(end)), to_numpy(std::move(tickets)));
            },
            nb::arg("channels"), nb::arg("volts"), nb::arg("slews"), nb::arg("measure") = nb::none(),
            nb::arg("t") = 0.0,
            "Time-true drive: segment k ramps channels[k] to volts[k] (V) at slews[k] (V/s, > 0), starting at\n"
            "max(t, now, end of the channel's previous ramp) (s); a channel may repeat (its ramps queue).\n"
            "Effective inputs are applied at every ramp breakpoint of a channel and its neighbours, in time\n"
            "order, by advance(). Returns (end times (s), tickets): a measured segment (measure[k] != 0)\n"
            "is measured at its ramp's end, read with take(tickets) after advance(); others get -1.\n"
            "Raises ValueError on bad input, changing nothing.")
        .def("advance", &BatchPlant::advance, nb::arg("t"),
             "Apply every ramp breakpoint and measurement up to time t (s).")
        .def_prop_ro("now", &BatchPlant::now, "Time (s) the plant has advanced to.")
        .def_prop_ro("settled_time", &BatchPlant::settled_time, "End (s) of the last scheduled ramp.")
        .def_prop_ro("pending", &BatchPlant::pending, "True while scheduled breakpoints or measurements remain.")
        .def(
            "take",
            [](BatchPlant &p, const ArrayLike &tickets_like) {
                const IndexArray tickets = as_indices(tickets_like, "tickets");
                std::vector<double> y(tickets.size());
                for (size_t k = 0; k < tickets.size(); ++k)
                    if (!p.take(tickets.data()[k], &y[k]))
                        throw std::invalid_argument("ticket " + std::to_string(tickets.data()[k]) +
                                                    " has no measurement (not reached by advance(), or taken)");
                return to_numpy(std::move(y));
            },
            nb::arg("tickets"),
            "The measurements (with noise, normalized units) of schedule() tickets that advance() passed;\n"
            "each ticket once.")
        .def("set_random_interfaces", &BatchPlant::set_random_interfaces, nb::arg("seed"), nb::arg("depth"),
             "Each channel: its own seeded random history (see FastPreisach.set_random_interface); voltages to 0.")
        .def("set_negative_saturation", &BatchPlant::set_negative_saturation, "Every channel saturated negative, 0 V.")
        .def("remnant", &BatchPlant::remnant, nb::arg("channel"), nb::arg("A"), nb::arg("reset_sign") = -1,
             "The channel's remnant curve (with its gain and offset, neighbours at 0 V); state unchanged.")
        .def("channel_operator", [](const BatchPlant &p, int ch) { return FastPreisach(p.channel(ch)); },
             nb::arg("channel"), "A copy of the channel's operator (shares the Everett table).");
}
