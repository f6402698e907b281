// Helpers shared by the binding files of remnant._sim.
#pragma once
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

namespace remnant::sim::py {

namespace nb = nanobind;

// Read-only 1-D float64 input (numpy converts other dtypes on the way in; no copy otherwise).
using DoubleArray = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using IndexArray = nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// An array-like argument (numpy array, list, tuple), converted by as_doubles / as_indices;
// shows as numpy.typing.ArrayLike in signatures.
struct ArrayLike {
    nb::handle h;
};

// Hand a vector's buffer to numpy without copying: the capsule owns it.
template <class T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T> &&values, std::initializer_list<size_t> shape) {
    auto *owned = new std::vector<T>(std::move(values));
    nb::capsule owner(owned, [](void *p) noexcept { delete static_cast<std::vector<T> *>(p); });
    return nb::ndarray<nb::numpy, T>(owned->data(), shape, owner);
}

template <class T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T> &&values) {
    const size_t size = values.size();
    return to_numpy(std::move(values), {size});
}

// Any array-like (list, tuple, numpy array of any dtype) as a 1-D array: numpy arrays that are
// already contiguous of the right dtype pass without a copy, the rest goes through
// numpy.ascontiguousarray.
template <class Array>
Array as_array(nb::handle h, const char *dtype, const char *what) {
    Array a;
    if (nb::try_cast(h, a, false)) return a;
    nb::object converted = nb::module_::import_("numpy").attr("ascontiguousarray")(h, nb::arg("dtype") = dtype);
    if (!nb::try_cast(converted, a, false))
        throw std::invalid_argument(std::string(what) + " must be a 1-D array of numbers");
    return a;
}
inline DoubleArray as_doubles(nb::handle h, const char *what) { return as_array<DoubleArray>(h, "float64", what); }
inline IndexArray as_indices(nb::handle h, const char *what) { return as_array<IndexArray>(h, "int64", what); }
inline DoubleArray as_doubles(const ArrayLike &a, const char *what) { return as_doubles(a.h, what); }
inline IndexArray as_indices(const ArrayLike &a, const char *what) { return as_indices(a.h, what); }

inline std::vector<double> to_vector(const DoubleArray &a) { return std::vector<double>(a.data(), a.data() + a.size()); }

}  // namespace remnant::sim::py

namespace nanobind::detail {
template <>
struct type_caster<remnant::sim::py::ArrayLike> {
    NB_TYPE_CASTER(remnant::sim::py::ArrayLike, const_name("numpy.typing.ArrayLike"))
    bool from_python(handle src, uint8_t, cleanup_list *) noexcept {
        value.h = src;
        return true;
    }
};
}  // namespace nanobind::detail

void bind_weights(nanobind::module_ &m);
void bind_operators(nanobind::module_ &m);
void bind_batch_plant(nanobind::module_ &m);
void bind_identification(nanobind::module_ &m);
void bind_laws(nanobind::module_ &m);
