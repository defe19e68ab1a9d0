#pragma once
// The array arguments of treemesh._core and treemesh._torch, checked before anything is
// copied: a numeric dtype (TypeError otherwise: object, string, complex and bool arrays are
// refused, never cast), the dimensions and column count, no view that claims more elements
// than its memory holds beyond kMaxRepeatedElements (a billion rows at stride 0 would be
// copied into gigabytes), finite coordinates and face corners inside V. Every message starts
// with the argument's name. Non-contiguous and negative-stride views are copied once by numpy.
// Arrays going out are the C++ vectors themselves, moved into a capsule that numpy frees.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::python {

namespace py = pybind11;

// A view whose elements share memory (zero or overlapping strides, as broadcast_to and
// as_strided make) may claim at most this many: the same bound as for tensor views in .pt
// files (docs/limits.md).
inline constexpr double kMaxRepeatedElements = double(1 << 24);

// Raises the Python exception `type` with `message` (the GIL must be held). [O(1)]
[[noreturn]] inline void raise(PyObject* type, const std::string& message) {
  PyErr_SetString(type, message.c_str());
  throw py::error_already_set();
}

// A C++ vector of fixed-size rows handed to numpy without a copy: the vector moves into a
// heap object that a capsule deletes when the array dies. Shape (rows, K). [O(1)]
template <typename T, size_t K>
py::array_t<T> rows_to_numpy(std::vector<std::array<T, K>>&& v) {
  static_assert(sizeof(std::array<T, K>) == K * sizeof(T), "rows must be packed");
  auto* owned = new std::vector<std::array<T, K>>(std::move(v));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<std::array<T, K>>*>(p); });
  if (owned->empty()) return py::array_t<T>(std::vector<py::ssize_t>{0, py::ssize_t(K)});
  return py::array_t<T>({py::ssize_t(owned->size()), py::ssize_t(K)}, owned->front().data(), free_it);
}
// The same for a vector of scalars: shape (n,). [O(1)]
template <typename T>
py::array_t<T> to_numpy(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  if (owned->empty()) return py::array_t<T>(std::vector<py::ssize_t>{0});
  return py::array_t<T>({py::ssize_t(owned->size())}, owned->data(), free_it);
}

// `obj` as a numpy array (a list becomes one) of `ndim` dimensions, the last one `cols` wide
// when ndim is 2, of an integer dtype (or a float one too when `floats`): checked on the
// array as given, before numpy converts anything. An empty array of any numeric dtype passes.
// [O(1)]
inline py::array numeric_array(const py::handle& obj, const char* what, int ndim, py::ssize_t cols, bool floats) {
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    raise(PyExc_TypeError, std::string(what) + ": not an array (" + std::string(py::str(py::type::of(obj).attr("__name__"))) + ")");
  }
  const char kind = a.dtype().kind();
  const bool ints = kind == 'i' || kind == 'u';
  if (!(ints || (kind == 'f' && (floats || a.size() == 0))))
    raise(PyExc_TypeError, std::string(what) + " must hold " + (floats ? "numbers" : "integers") + ", got dtype " +
                               std::string(py::str(a.dtype())));
  if (a.ndim() != ndim || (ndim == 2 && a.shape(1) != cols)) {
    std::string shape;
    for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
    raise(PyExc_ValueError, std::string(what) + " must be " +
                                (ndim == 2 ? "#" + std::string(what) + " by " + std::to_string(cols) : "one-dimensional") +
                                ", got shape (" + shape + (a.ndim() == 1 ? ",)" : ")"));
  }
  // The bytes the view spans; fewer than its elements need means they repeat.
  double span = double(a.itemsize()), claimed = double(a.size());
  for (py::ssize_t i = 0; i < a.ndim(); ++i)
    if (a.shape(i) > 0) span += std::fabs(double(a.strides(i))) * double(a.shape(i) - 1);
  if (a.size() > 0 && claimed * double(a.itemsize()) > span && claimed > kMaxRepeatedElements)
    raise(PyExc_ValueError, std::string(what) + " claims " + std::to_string(a.shape(0)) + " rows over " +
                                std::to_string((long long)span) +
                                " bytes of memory (zero or overlapping strides): a copy of it would not fit; pass a real array");
  return a;
}

// A number array of shape (n, 3) as double rows (ints and floats of any width). [O(n)]
inline std::vector<Vec3> vec3_rows(const py::handle& obj, const char* what) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(numeric_array(obj, what, 2, 3, true));
  if (!a) raise(PyExc_ValueError, std::string(what) + ": not convertible to float64");
  std::vector<Vec3> out(size_t(a.shape(0)));
  if (!out.empty()) std::memcpy(out.data(), a.data(), out.size() * sizeof(Vec3));
  return out;
}

// An integer array of shape (m, K), or (m,) when K is 0, as int64 in C order. [O(m)]
inline py::array_t<int64_t> int64_array(const py::handle& obj, const char* what, size_t K) {
  auto a = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(
      numeric_array(obj, what, K ? 2 : 1, py::ssize_t(K), false));
  if (!a) raise(PyExc_ValueError, std::string(what) + ": not convertible to int64");
  return a;
}

// The same as int32 rows; every value must fit int32 (a wider one would wrap into a
// valid-looking index; uint64 above 2^63 arrives negative and is refused too). [O(m)]
template <size_t K>
std::vector<std::array<int32_t, K>> int_rows(const py::handle& obj, const char* what) {
  const py::array_t<int64_t> a = int64_array(obj, what, K);
  std::vector<std::array<int32_t, K>> out(size_t(a.shape(0)));
  const int64_t* p = a.data();
  for (size_t i = 0; i < out.size(); ++i)
    for (size_t k = 0; k < K; ++k) {
      const int64_t v = p[i * K + k];
      if (v < INT32_MIN || v > INT32_MAX)
        raise(PyExc_ValueError, std::string(what) + "[" + std::to_string(i) + ", " + std::to_string(k) + "] = " +
                                    std::to_string(v) + " does not fit int32");
      out[i][k] = int32_t(v);
    }
  return out;
}

// A one-dimensional integer array as int32, each value range-checked. [O(n)]
inline std::vector<int32_t> int_vector(const py::handle& obj, const char* what) {
  const py::array_t<int64_t> a = int64_array(obj, what, 0);
  std::vector<int32_t> out(size_t(a.shape(0)));
  for (size_t i = 0; i < out.size(); ++i) {
    const int64_t v = a.data()[i];
    if (v < INT32_MIN || v > INT32_MAX)
      raise(PyExc_ValueError, std::string(what) + "[" + std::to_string(i) + "] = " + std::to_string(v) + " does not fit int32");
    out[i] = int32_t(v);
  }
  return out;
}

// Every coordinate finite. [O(n)]
template <typename T, size_t K>
void check_finite(const std::vector<std::array<T, K>>& rows, const char* what) {
  for (size_t i = 0; i < rows.size(); ++i)
    for (size_t k = 0; k < K; ++k)
      if (!std::isfinite(rows[i][k]))
        raise(PyExc_ValueError, std::string(what) + "[" + std::to_string(i) + ", " + std::to_string(k) + "] = " +
                                    std::to_string(rows[i][k]) + " is not finite");
}

// Every corner of F a row of a V with n rows; `fn` and `vn` name them in errors. [O(F)]
inline void check_corners(const std::vector<std::array<int32_t, 3>>& F, size_t n, const char* fn, const char* vn) {
  for (size_t f = 0; f < F.size(); ++f)
    for (size_t k = 0; k < 3; ++k)
      if (F[f][k] < 0 || size_t(F[f][k]) >= n)
        raise(PyExc_ValueError, std::string(fn) + "[" + std::to_string(f) + ", " + std::to_string(k) + "] = " +
                                    std::to_string(F[f][k]) + " is not a row of " + vn + " (" + std::to_string(n) +
                                    " rows)");
}

// V (#V by 3 numbers, finite) and F (#F by 3 integers, each a row of V) as a Mesh; `vn` and
// `fn` name them in errors. [O(V + F)]
inline Mesh checked_mesh(const py::handle& V, const py::handle& F, const char* vn, const char* fn) {
  Mesh m;
  m.V = vec3_rows(V, vn);
  m.F = int_rows<3>(F, fn);
  check_finite(m.V, vn);
  check_corners(m.F, m.V.size(), fn, vn);
  return m;
}

}  // namespace treemesh::python
