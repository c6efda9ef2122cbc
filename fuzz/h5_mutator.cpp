#include "fuzz/h5_mutator.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include "fuzz/fuzz_util.h"

namespace idm::fuzz {
namespace {

// Closes an hid_t of any kind at scope exit.
struct Id {
  hid_t id = -1;
  explicit Id(hid_t i) : id(i) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  ~Id() {
    if (id >= 0) H5Idec_ref(id);
  }
  bool ok() const { return id >= 0; }
};

void Quiet() {
  static const bool done = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)done;
}

bool IsInteger(H5Kind k) {
  return k != H5Kind::kFloat32 && k != H5Kind::kFloat64 && k != H5Kind::kString;
}

hid_t FileType(H5Kind k) {
  switch (k) {
    case H5Kind::kInt8:
      return H5T_STD_I8LE;
    case H5Kind::kUint8:
      return H5T_STD_U8LE;
    case H5Kind::kInt16:
      return H5T_STD_I16LE;
    case H5Kind::kUint16:
      return H5T_STD_U16LE;
    case H5Kind::kInt32:
      return H5T_STD_I32LE;
    case H5Kind::kUint32:
      return H5T_STD_U32LE;
    case H5Kind::kInt64:
      return H5T_STD_I64LE;
    case H5Kind::kUint64:
      return H5T_STD_U64LE;
    case H5Kind::kFloat32:
      return H5T_IEEE_F32LE;
    case H5Kind::kFloat64:
      return H5T_IEEE_F64LE;
    case H5Kind::kString:
      break;
  }
  return H5T_IEEE_F64LE;
}

// Range of an integer kind, for clamping.
void Range(H5Kind k, long double* lo, long double* hi) {
  switch (k) {
    case H5Kind::kInt8:
      *lo = -128;
      *hi = 127;
      return;
    case H5Kind::kUint8:
      *lo = 0;
      *hi = 255;
      return;
    case H5Kind::kInt16:
      *lo = -32768;
      *hi = 32767;
      return;
    case H5Kind::kUint16:
      *lo = 0;
      *hi = 65535;
      return;
    case H5Kind::kInt32:
      *lo = -2147483648.0L;
      *hi = 2147483647.0L;
      return;
    case H5Kind::kUint32:
      *lo = 0;
      *hi = 4294967295.0L;
      return;
    case H5Kind::kInt64:
      *lo = static_cast<long double>(std::numeric_limits<int64_t>::min());
      *hi = static_cast<long double>(std::numeric_limits<int64_t>::max());
      return;
    default:
      *lo = 0;
      *hi = static_cast<long double>(std::numeric_limits<uint64_t>::max());
  }
}

int64_t Product(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

struct VisitContext {
  H5Model* model;
};

bool ReadDataset(hid_t ds, H5Dataset* out) {
  Id type(H5Dget_type(ds)), space(H5Dget_space(ds));
  if (!type.ok() || !space.ok()) return false;
  const int rank = H5Sget_simple_extent_ndims(space.id);
  if (rank < 0 || rank > 8) return false;
  std::vector<hsize_t> dims(static_cast<size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.id, dims.data(), nullptr);
  out->shape.assign(dims.begin(), dims.end());
  if (Product(out->shape) > kMaxElements) return false;
  const size_t n = static_cast<size_t>(Product(out->shape));
  const H5T_class_t cls = H5Tget_class(type.id);
  const size_t size = H5Tget_size(type.id);
  {
    Id dcpl(H5Dget_create_plist(ds));
    if (dcpl.ok() && H5Pget_layout(dcpl.id) == H5D_CHUNKED && rank > 0) {
      std::vector<hsize_t> chunk(static_cast<size_t>(rank));
      H5Pget_chunk(dcpl.id, rank, chunk.data());
      out->chunk_rows = static_cast<int64_t>(chunk[0]);
      out->gzip = H5Pget_nfilters(dcpl.id) > 0;
    }
  }
  if (cls == H5T_INTEGER) {
    const bool is_signed = H5Tget_sign(type.id) != H5T_SGN_NONE;
    static const H5Kind kSigned[] = {H5Kind::kInt8, H5Kind::kInt16, H5Kind::kInt32, H5Kind::kInt64};
    static const H5Kind kUnsigned[] = {H5Kind::kUint8, H5Kind::kUint16, H5Kind::kUint32,
                                       H5Kind::kUint64};
    const int idx = size <= 1 ? 0 : size <= 2 ? 1 : size <= 4 ? 2 : 3;
    out->kind = is_signed ? kSigned[idx] : kUnsigned[idx];
    out->values.resize(n);
    if (is_signed) {
      std::vector<int64_t> v(n);
      if (n && H5Dread(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
        return false;
      std::copy(v.begin(), v.end(), out->values.begin());
    } else {
      std::vector<uint64_t> v(n);
      if (n && H5Dread(ds, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
        return false;
      std::copy(v.begin(), v.end(), out->values.begin());
    }
    return true;
  }
  if (cls == H5T_FLOAT) {
    out->kind = size <= 4 ? H5Kind::kFloat32 : H5Kind::kFloat64;
    std::vector<double> v(n);
    if (n && H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
      return false;
    out->values.assign(v.begin(), v.end());
    return true;
  }
  if (cls == H5T_STRING) {
    out->kind = H5Kind::kString;
    out->strings.clear();
    if (H5Tis_variable_str(type.id) > 0) {
      Id mem(H5Tcopy(H5T_C_S1));
      H5Tset_size(mem.id, H5T_VARIABLE);
      std::vector<char*> p(std::max<size_t>(n, 1), nullptr);
      if (n && H5Dread(ds, mem.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()) < 0) return false;
      for (size_t i = 0; i < n; ++i) out->strings.push_back(p[i] ? p[i] : "");
      if (n) H5Dvlen_reclaim(mem.id, space.id, H5P_DEFAULT, p.data());
    } else {
      out->fixed_length_strings = true;
      Id mem(H5Tcopy(H5T_C_S1));
      H5Tset_size(mem.id, size);
      std::vector<char> buf(n * size + 1, '\0');
      if (n && H5Dread(ds, mem.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0) return false;
      for (size_t i = 0; i < n; ++i) {
        const char* s = buf.data() + i * size;
        out->strings.emplace_back(s, strnlen(s, size));
      }
    }
    return true;
  }
  return false;
}

herr_t VisitLink(hid_t group, const char* name, const H5L_info_t* info, void* data) {
  if (info->type != H5L_TYPE_HARD) return 0;
  Id obj(H5Oopen(group, name, H5P_DEFAULT));
  if (!obj.ok() || H5Iget_type(obj.id) != H5I_DATASET) return 0;
  H5Dataset d;
  if (ReadDataset(obj.id, &d)) (*static_cast<VisitContext*>(data)->model)[name] = std::move(d);
  return 0;
}

bool WriteDataset(hid_t file, const std::string& key, const H5Dataset& d) {
  Id lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl.id, 1);
  std::vector<hsize_t> dims(d.shape.begin(), d.shape.end());
  Id space(d.shape.empty() ? H5Screate(H5S_SCALAR)
                           : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  if (!space.ok()) return false;
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE));
  const bool any_zero = std::find(dims.begin(), dims.end(), 0) != dims.end();
  if (d.chunk_rows > 0 && !dims.empty() && !any_zero) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = std::min<hsize_t>(static_cast<hsize_t>(d.chunk_rows), dims[0]);
    H5Pset_chunk(dcpl.id, static_cast<int>(chunk.size()), chunk.data());
    if (d.gzip) H5Pset_deflate(dcpl.id, 1);
  }
  const size_t n = static_cast<size_t>(Product(d.shape));
  if (d.kind == H5Kind::kString) {
    Id type(H5Tcopy(H5T_C_S1));
    size_t width = 1;
    for (const auto& s : d.strings) width = std::max(width, s.size());
    H5Tset_size(type.id, d.fixed_length_strings ? width : H5T_VARIABLE);
    H5Tset_cset(type.id, H5T_CSET_UTF8);
    Id ds(H5Dcreate2(file, key.c_str(), type.id, space.id, lcpl.id, dcpl.id, H5P_DEFAULT));
    if (!ds.ok()) return false;
    std::vector<std::string> s(n);
    for (size_t i = 0; i < n; ++i) s[i] = d.strings.empty() ? "" : d.strings[i % d.strings.size()];
    if (n == 0) return true;
    if (d.fixed_length_strings) {
      std::vector<char> buf(n * width, '\0');
      for (size_t i = 0; i < n; ++i) std::memcpy(buf.data() + i * width, s[i].data(), s[i].size());
      return H5Dwrite(ds.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) >= 0;
    }
    std::vector<const char*> p(n);
    for (size_t i = 0; i < n; ++i) p[i] = s[i].c_str();
    return H5Dwrite(ds.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()) >= 0;
  }
  Id ds(H5Dcreate2(file, key.c_str(), FileType(d.kind), space.id, lcpl.id, dcpl.id, H5P_DEFAULT));
  if (!ds.ok()) return false;
  if (n == 0) return true;
  auto value = [&](size_t i) { return d.values.empty() ? 0.0L : d.values[i % d.values.size()]; };
  if (!IsInteger(d.kind)) {
    std::vector<double> v(n);
    for (size_t i = 0; i < n; ++i) {
      const long double x = value(i);
      v[i] = std::isfinite(x) && std::fabs(x) > std::numeric_limits<double>::max()
                 ? std::copysign(std::numeric_limits<double>::infinity(), static_cast<double>(x))
                 : static_cast<double>(x);
    }
    return H5Dwrite(ds.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0;
  }
  long double lo, hi;
  Range(d.kind, &lo, &hi);
  const bool is_signed = lo < 0;
  std::vector<int64_t> vs(is_signed ? n : 0);
  std::vector<uint64_t> vu(is_signed ? 0 : n);
  for (size_t i = 0; i < n; ++i) {
    long double x = value(i);
    x = std::isnan(x) ? 0.0L : std::clamp(std::trunc(x), lo, hi);
    if (is_signed) {
      vs[i] = static_cast<int64_t>(x);
    } else {
      vu[i] = static_cast<uint64_t>(x);
    }
  }
  return is_signed
             ? H5Dwrite(ds.id, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, vs.data()) >= 0
             : H5Dwrite(ds.id, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, vu.data()) >= 0;
}

// ---- Mutations ---------------------------------------------------------------------------------

using Rng = std::mt19937;

size_t Pick(Rng& rng, size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(rng); }

long double SpecialValue(Rng& rng) {
  static const long double kValues[] = {
      0,
      1,
      -1,
      2,
      7,
      14,
      16,
      255,
      256,
      -128,
      65535,
      0.5,
      -0.5,
      1e-300,
      1e9,
      1e11,
      1e18,
      3.5e38,
      1e300,
      -1e300,
      2147483647.0L,
      -2147483648.0L,
      4294967295.0L,
      4294967296.0L,
      static_cast<long double>(std::numeric_limits<int64_t>::max()),
      static_cast<long double>(std::numeric_limits<int64_t>::min()),
      static_cast<long double>(std::numeric_limits<uint64_t>::max()),
      std::numeric_limits<long double>::quiet_NaN(),
      std::numeric_limits<long double>::infinity(),
      -std::numeric_limits<long double>::infinity()};
  return kValues[Pick(rng, sizeof(kValues) / sizeof(kValues[0]))];
}

std::string RandomKey(Rng& rng, const H5Model& m, const std::vector<std::string>& known) {
  if (!known.empty() && (m.empty() || rng() % 3 != 0)) return known[Pick(rng, known.size())];
  if (!m.empty() && rng() % 2) {
    auto it = m.begin();
    std::advance(it, static_cast<long>(Pick(rng, m.size())));
    return it->first;
  }
  static const char* kOther[] = {"x", "a/b", "state", "frames/x", "idm/fps/extra"};
  return kOther[Pick(rng, 5)];
}

// Resizes to `shape` (element count <= kMaxElements), keeping values cyclically.
void Reshape(H5Dataset* d, std::vector<int64_t> shape) {
  if (Product(shape) > kMaxElements) return;
  const size_t n = static_cast<size_t>(Product(shape));
  if (d->kind == H5Kind::kString) {
    std::vector<std::string> s(n);
    for (size_t i = 0; i < n; ++i)
      s[i] = d->strings.empty() ? "" : d->strings[i % d->strings.size()];
    d->strings = std::move(s);
  } else {
    std::vector<long double> v(n);
    for (size_t i = 0; i < n; ++i) v[i] = d->values.empty() ? 0 : d->values[i % d->values.size()];
    d->values = std::move(v);
  }
  d->shape = std::move(shape);
}

int64_t RandomDim(Rng& rng, int64_t old) {
  switch (rng() % 6) {
    case 0:
      return 0;
    case 1:
      return 1;
    case 2:
      return old > 0 ? old - 1 : 2;
    case 3:
      return old + 1;
    case 4:
      return old * 2 + 1;
    default:
      return static_cast<int64_t>(rng() % 20);
  }
}

void MutateOnce(Rng& rng, H5Model* m, const std::vector<std::string>& known) {
  const unsigned op = rng() % 12;
  if (m->empty() || op == 0) {  // add a dataset (a known key, a copy of another one)
    H5Dataset d;
    if (!m->empty() && rng() % 2) {
      auto it = m->begin();
      std::advance(it, static_cast<long>(Pick(rng, m->size())));
      d = it->second;
    } else {
      d.kind = static_cast<H5Kind>(Pick(rng, 11));
      d.shape = {static_cast<int64_t>(rng() % 8)};
      if (rng() % 2) d.shape.push_back(static_cast<int64_t>(rng() % 16));
      Reshape(&d, d.shape);
      if (d.kind == H5Kind::kString) {
        for (auto& s : d.strings) s = "x";
      }
    }
    (*m)[RandomKey(rng, *m, known)] = std::move(d);
    return;
  }
  auto it = m->begin();
  std::advance(it, static_cast<long>(Pick(rng, m->size())));
  H5Dataset& d = it->second;
  switch (op) {
    case 1:  // delete
      m->erase(it);
      return;
    case 2: {  // rename
      H5Dataset copy = std::move(d);
      m->erase(it);
      (*m)[RandomKey(rng, *m, known)] = std::move(copy);
      return;
    }
    case 3: {  // rows
      std::vector<int64_t> s = d.shape.empty() ? std::vector<int64_t>{1} : d.shape;
      s[0] = RandomDim(rng, s[0]);
      Reshape(&d, s);
      return;
    }
    case 4: {  // another dimension
      if (d.shape.empty()) return Reshape(&d, {RandomDim(rng, 1)});
      std::vector<int64_t> s = d.shape;
      const size_t k = Pick(rng, s.size());
      s[k] = RandomDim(rng, s[k]);
      return Reshape(&d, s);
    }
    case 5: {  // rank: scalar, flatten, add or drop a dimension
      std::vector<int64_t> s = d.shape;
      switch (rng() % 4) {
        case 0:
          s.clear();
          break;
        case 1:
          s = {Product(d.shape)};
          break;
        case 2:
          s.push_back(rng() % 2 ? 1 : 2);
          break;
        default:
          if (!s.empty()) s.pop_back();
      }
      return Reshape(&d, s);
    }
    case 6: {  // dtype
      const H5Kind k = static_cast<H5Kind>(Pick(rng, 11));
      if (k == H5Kind::kString && d.kind != H5Kind::kString) {
        d.strings.assign(d.values.size(), "");
        for (size_t i = 0; i < d.values.size(); ++i)
          d.strings[i] = std::to_string(static_cast<double>(d.values[i]));
        d.values.clear();
      } else if (k != H5Kind::kString && d.kind == H5Kind::kString) {
        d.values.assign(d.strings.size(), 0);
        d.strings.clear();
      }
      d.kind = k;
      if (k == H5Kind::kString && rng() % 2) d.fixed_length_strings = !d.fixed_length_strings;
      return;
    }
    case 7:  // layout
      d.chunk_rows = rng() % 2 ? 0 : 1 + static_cast<int64_t>(rng() % 4);
      d.gzip = rng() % 2;
      return;
    case 8: {  // strings
      if (d.kind != H5Kind::kString) break;
      if (d.strings.empty()) return Reshape(&d, {1});
      std::string& s = d.strings[Pick(rng, d.strings.size())];
      static const char* kStrings[] = {
          "", "stableidm_predictions", "..", "/", "a/../b", "0", "-1", "\xff\xfe", "task_1"};
      if (rng() % 2) {
        s = kStrings[Pick(rng, 9)];
      } else if (!s.empty()) {
        s[Pick(rng, s.size())] = static_cast<char>(rng());
      } else {
        s.assign(1 + rng() % 300, static_cast<char>('a' + rng() % 26));
      }
      return;
    }
    default:
      break;
  }
  // Values: one, a run, or all of a dataset.
  if (d.kind == H5Kind::kString || d.values.empty()) return;
  const long double v = SpecialValue(rng);
  switch (rng() % 4) {
    case 0:
      std::fill(d.values.begin(), d.values.end(), v);
      return;
    case 1: {  // one value; the first and last ones (spans, ranges) a third of the time
      const size_t r = rng() % 6;
      const size_t at = r == 0 ? 0 : r == 1 ? d.values.size() - 1 : Pick(rng, d.values.size());
      d.values[at] = rng() % 2 ? v : -d.values[at] + (rng() % 2 ? 1 : 0);
      return;
    }
    case 2: {  // descending / shuffled rows break monotonic columns such as timestamps
      std::shuffle(d.values.begin(), d.values.end(), rng);
      return;
    }
    default: {
      const size_t at = Pick(rng, d.values.size());
      const size_t len = std::min(d.values.size() - at, 1 + Pick(rng, 16));
      std::fill(d.values.begin() + static_cast<long>(at),
                d.values.begin() + static_cast<long>(at + len), v);
    }
  }
}

}  // namespace

bool LoadH5Image(const uint8_t* data, size_t size, H5Model* model) {
  Quiet();
  model->clear();
  if (size < 8 || std::memcmp(data, "\x89HDF\r\n\x1a\n", 8) != 0) return false;
  Id fapl(H5Pcreate(H5P_FILE_ACCESS));
  H5Pset_fapl_core(fapl.id, 1 << 16, 0);
  if (H5Pset_file_image(fapl.id, const_cast<uint8_t*>(data), size) < 0) return false;
  Id file(H5Fopen("idm_fuzz_in.h5", H5F_ACC_RDONLY, fapl.id));
  if (!file.ok()) return false;
  VisitContext ctx{model};
  H5Lvisit(file.id, H5_INDEX_NAME, H5_ITER_INC, VisitLink, &ctx);
  return true;
}

std::string SaveH5Image(const H5Model& model) {
  Quiet();
  // Through a scratch file: H5Fget_file_image on a file still open for writing returns a
  // superblock whose checksum does not match yet (libhdf5 1.10), so write, close, read back.
  const std::string path = ScratchDir() + "/mutator_out.h5";
  {
    Id fapl(H5Pcreate(H5P_FILE_ACCESS));
    H5Pset_libver_bounds(fapl.id, H5F_LIBVER_V18, H5F_LIBVER_V18);
    Id file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id));
    if (!file.ok()) return "";
    for (const auto& [key, d] : model) {
      if (!WriteDataset(file.id, key, d)) return "";
    }
    if (H5Fflush(file.id, H5F_SCOPE_GLOBAL) < 0) return "";
  }
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

size_t MutateH5(uint8_t* data, size_t size, size_t max_size, unsigned int seed,
                const std::vector<std::string>& known_keys) {
  Rng rng(seed);
  H5Model original;
  LoadH5Image(data, size, &original);
  for (int attempt = 0; attempt < 8; ++attempt) {
    H5Model m = original;
    const int steps = 1 + static_cast<int>(rng() % 3);
    for (int i = 0; i < steps; ++i) MutateOnce(rng, &m, known_keys);
    const std::string bytes = SaveH5Image(m);
    if (bytes.empty() || bytes.size() > max_size) continue;
    std::memcpy(data, bytes.data(), bytes.size());
    return bytes.size();
  }
  return size;
}

}  // namespace idm::fuzz
