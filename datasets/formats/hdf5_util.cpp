#include "datasets/formats/hdf5_util.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <type_traits>

#include <hdf5.h>

#include "common/error.h"
#include "common/io_error.h"

namespace idm::h5 {
namespace {

static_assert(std::is_same<hid_t, int64_t>::value,
              "hid_t is expected to be int64_t (HDF5 >= 1.10)");

// HDF5 prints its error stack to stderr by default; messages go into our exceptions instead. The
// setting is per thread in thread-safe builds, so every entry point calls this.
void QuietErrors() {
  thread_local bool done = false;
  if (!done) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    done = true;
  }
}

herr_t WalkCallback(unsigned n, const H5E_error2_t* err, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (n == 0 && err->desc) *out = err->desc;
  return 0;
}

// The innermost message of the current error stack ("" when none).
std::string LastError() {
  std::string msg;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, WalkCallback, &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg.empty() ? "an HDF5 error" : msg;
}

// Closes an hid_t of any kind when it goes out of scope.
class Handle {
 public:
  explicit Handle(hid_t id = -1) : id_(id) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() {
    if (id_ >= 0) H5Idec_ref(id_);
  }
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
};

std::string ClassName(hid_t type) {
  const size_t size = H5Tget_size(type);
  switch (H5Tget_class(type)) {
    case H5T_INTEGER:
      return std::string(H5Tget_sign(type) == H5T_SGN_NONE ? "uint" : "int") +
             std::to_string(8 * size);
    case H5T_FLOAT:
      return "float" + std::to_string(8 * size);
    case H5T_STRING:
      return "string";
    case H5T_COMPOUND:
      return "compound";
    case H5T_ENUM:
      return "enum";
    default:
      return "non-numeric";
  }
}

hid_t MemType(Type t) {
  switch (t) {
    case Type::kFloat64:
      return H5T_NATIVE_DOUBLE;
    case Type::kFloat32:
      return H5T_NATIVE_FLOAT;
    case Type::kInt64:
      return H5T_NATIVE_INT64;
    case Type::kUint8:
      return H5T_NATIVE_UINT8;
  }
  return H5T_NATIVE_DOUBLE;
}

// Little-endian file types, whatever the host.
hid_t FileType(Type t) {
  switch (t) {
    case Type::kFloat64:
      return H5T_IEEE_F64LE;
    case Type::kFloat32:
      return H5T_IEEE_F32LE;
    case Type::kInt64:
      return H5T_STD_I64LE;
    case Type::kUint8:
      return H5T_STD_U8LE;
  }
  return H5T_IEEE_F64LE;
}

// Whether each prefix of `key` exists as a link, so H5Oopen does not fail on a missing group.
bool LinkExists(hid_t file, const std::string& key) {
  size_t pos = 0;
  while (true) {
    const size_t slash = key.find('/', pos);
    const std::string prefix = key.substr(0, slash);
    if (!prefix.empty() && H5Lexists(file, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    pos = slash + 1;
  }
}

H5O_type_t ObjectType(hid_t file, const std::string& key) {
  if (key.empty() || !LinkExists(file, key)) return H5O_TYPE_UNKNOWN;
  H5O_info_t info;
  if (H5Oget_info_by_name2(file, key.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) {
    H5Eclear2(H5E_DEFAULT);
    return H5O_TYPE_UNKNOWN;
  }
  return info.type;
}

}  // namespace

int64_t DatasetInfo::NumElements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

bool IsHdf5File(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in.gcount() == 8 && std::memcmp(sig, "\x89HDF\r\n\x1a\n", 8) == 0;
}

File File::Open(const std::string& path) {
  QuietErrors();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    ThrowInputError(path, "", "an HDF5 file", "no such file");
  }
  if (!IsHdf5File(path)) ThrowInputError(path, "", "an HDF5 file", "no HDF5 signature");
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) ThrowInputError(path, "", "a readable HDF5 file", LastError() + " (truncated?)");
  return File(id, path);
}

// The bytes of a file built in memory (the core driver without a backing store), taken when HDF5
// frees its image at H5Fclose: then the file is final (the superblock's status flags cleared and
// its checksum recomputed; H5Fget_file_image's copy of a file open for writing clears the flags
// without the checksum, and HDF5 1.10 refuses to open it).
struct File::MemoryImage {
  std::vector<char> bytes;
  size_t allocated = 0;
  bool taken = false;
};

namespace {
void* ImageMalloc(size_t size, H5FD_file_image_op_t, void* udata) {
  static_cast<File::MemoryImage*>(udata)->allocated = size;
  return std::malloc(size);
}
void* ImageMemcpy(void* dest, const void* src, size_t size, H5FD_file_image_op_t, void*) {
  return std::memcpy(dest, src, size);
}
void* ImageRealloc(void* ptr, size_t size, H5FD_file_image_op_t, void* udata) {
  static_cast<File::MemoryImage*>(udata)->allocated = size;
  return std::realloc(ptr, size);
}
herr_t ImageFree(void* ptr, H5FD_file_image_op_t op, void* udata) {
  auto* image = static_cast<File::MemoryImage*>(udata);
  const auto* b = static_cast<const unsigned char*>(ptr);
  // Superblock version 2 (the v1.8 bounds of Create), 8-byte addresses: the end-of-file
  // address, little-endian, at byte 28.
  if (op == H5FD_FILE_IMAGE_OP_FILE_CLOSE && b && image->allocated >= 48 &&
      std::memcmp(b, "\x89HDF\r\n\x1a\n", 8) == 0 && b[8] == 2 && b[9] == 8) {
    uint64_t eof = 0;
    for (int i = 7; i >= 0; --i) eof = eof << 8 | b[28 + i];
    if (eof <= image->allocated) {
      image->bytes.assign(b, b + eof);
      image->taken = true;
    }
  }
  std::free(ptr);
  return 0;
}
void* UdataCopy(void* udata) { return udata; }
herr_t UdataFree(void*) { return 0; }
}  // namespace

File File::Create(const std::string& path) {
  QuietErrors();
  auto image = std::make_unique<MemoryImage>();
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18);
  // Built in memory and written by Close() with every write checked: HDF5 1.10 cannot get over
  // a failed write to disk (a full disk, a file larger than ulimit -f): H5Fclose then fails
  // with "slist already enabled?", leaves the file open inside the library and the process
  // segfaults at exit.
  H5Pset_fapl_core(fapl.get(), size_t{1} << 20, /*backing_store=*/false);
  H5FD_file_image_callbacks_t callbacks = {ImageMalloc, ImageMemcpy, ImageRealloc, ImageFree,
                                           UdataCopy,   UdataFree,   image.get()};
  H5Pset_file_image_callbacks(fapl.get(), &callbacks);
  Handle fcpl(H5Pcreate(H5P_FILE_CREATE));
  H5Pset_obj_track_times(fcpl.get(), false);
  const hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get());
  if (id < 0) ThrowInputError(path, "", "a writable HDF5 file", LastError());
  File f(id, path);
  f.image_ = std::move(image);
  return f;
}

File::File(int64_t id, std::string path) : id_(id), path_(std::move(path)) {}

File::File(File&& other) noexcept
    : id_(other.id_), path_(std::move(other.path_)), image_(std::move(other.image_)) {
  other.id_ = -1;
}

File& File::operator=(File&& other) noexcept {
  if (this != &other) {
    if (id_ >= 0) H5Fclose(id_);
    id_ = other.id_;
    path_ = std::move(other.path_);
    image_ = std::move(other.image_);
    other.id_ = -1;
  }
  return *this;
}

File::~File() {
  if (id_ >= 0) {
    H5Fclose(id_);  // a file being written is in memory: closing it touches no disk
    H5Eclear2(H5E_DEFAULT);
  }
}

void File::Close() {
  QuietErrors();
  if (id_ < 0) return;
  const hid_t id = id_;
  id_ = -1;
  if (H5Fclose(id) < 0) ThrowInputError(path_, "", "a complete HDF5 file", LastError());
  if (!image_) return;  // opened for reading
  IDM_ASSERT(image_->taken, "the in-memory HDF5 file " << path_ << " gave no image at close");
  WriteBytes(path_, image_->bytes.data(), image_->bytes.size());  // IoError when it fails
  image_.reset();
}

bool File::HasDataset(const std::string& key) const {
  QuietErrors();
  return ObjectType(id_, key) == H5O_TYPE_DATASET;
}

bool File::HasGroup(const std::string& key) const {
  QuietErrors();
  return ObjectType(id_, key) == H5O_TYPE_GROUP;
}

DatasetInfo File::Info(const std::string& key) const {
  QuietErrors();
  if (!HasDataset(key)) ThrowInputError(path_, key, "a dataset", "missing");
  Handle ds(H5Dopen2(id_, key.c_str(), H5P_DEFAULT));
  if (!ds.ok()) ThrowInputError(path_, key, "a readable dataset", LastError());
  Handle space(H5Dget_space(ds.get()));
  Handle type(H5Dget_type(ds.get()));
  DatasetInfo info;
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) ThrowInputError(path_, key, "a simple dataspace", LastError());
  std::vector<hsize_t> dims(rank);
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  for (hsize_t d : dims) info.shape.push_back(static_cast<int64_t>(d));
  if (H5Sget_simple_extent_type(space.get()) == H5S_NULL) info.shape = {0};
  info.dtype = ClassName(type.get());
  const H5T_class_t cls = H5Tget_class(type.get());
  info.numeric = cls == H5T_INTEGER || cls == H5T_FLOAT;
  info.stored_bytes = static_cast<int64_t>(H5Dget_storage_size(ds.get()));
  return info;
}

void CheckDeclaredSize(const DatasetInfo& info, int64_t element_bytes, const std::string& path,
                       const std::string& key) {
  // In long double: a declared shape such as (2^40, 2^40) overflows int64.
  long double declared = static_cast<long double>(element_bytes);
  for (int64_t d : info.shape) declared *= static_cast<long double>(d);
  const long double allowed = std::max(
      static_cast<long double>(kAlwaysAllowedBytes),
      static_cast<long double>(kMaxExpansion) * static_cast<long double>(info.stored_bytes));
  if (declared > allowed) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.4Lg", declared);
    ThrowInputError(path, key,
                    "a dataset no larger than its file can hold (at most " +
                        std::to_string(kMaxExpansion) + "x its stored bytes)",
                    "declared " + ShapeString(info.shape) + " (" + buf + " bytes to read) with " +
                        std::to_string(info.stored_bytes) + " bytes stored");
  }
}

template <typename T>
std::vector<T> File::Read(const std::string& key, int64_t mem_type) const {
  const DatasetInfo info = Info(key);
  if (!info.numeric) {
    ThrowInputError(path_, key, "a numeric (integer or float) dataset", info.dtype);
  }
  CheckDeclaredSize(info, static_cast<int64_t>(sizeof(T)), path_, key);
  std::vector<T> out(static_cast<size_t>(info.NumElements()));
  if (out.empty()) return out;
  Handle ds(H5Dopen2(id_, key.c_str(), H5P_DEFAULT));
  if (H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
    ThrowInputError(path_, key, "a readable dataset", LastError() + " (truncated or corrupt?)");
  }
  return out;
}

std::vector<double> File::ReadDouble(const std::string& key) const {
  QuietErrors();
  return Read<double>(key, H5T_NATIVE_DOUBLE);
}
std::vector<int64_t> File::ReadInt64(const std::string& key) const {
  QuietErrors();
  return Read<int64_t>(key, H5T_NATIVE_INT64);
}
std::vector<float> File::ReadFloat(const std::string& key) const {
  QuietErrors();
  return Read<float>(key, H5T_NATIVE_FLOAT);
}
std::vector<uint8_t> File::ReadUint8(const std::string& key) const {
  QuietErrors();
  return Read<uint8_t>(key, H5T_NATIVE_UINT8);
}

void File::EnsureGroup(const std::string& group) {
  if (group.empty() || HasGroup(group)) return;
  const size_t slash = group.rfind('/');
  if (slash != std::string::npos) EnsureGroup(group.substr(0, slash));
  Handle gcpl(H5Pcreate(H5P_GROUP_CREATE));
  H5Pset_obj_track_times(gcpl.get(), false);
  Handle g(H5Gcreate2(id_, group.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT));
  if (!g.ok()) ThrowInputError(path_, group, "a new group", LastError());
}

void File::Write(const std::string& key, const std::vector<int64_t>& shape, Type type,
                 const void* data, const WriteOptions& options) {
  QuietErrors();
  const size_t slash = key.rfind('/');
  if (slash != std::string::npos) EnsureGroup(key.substr(0, slash));
  std::vector<hsize_t> dims(shape.begin(), shape.end());
  Handle space(shape.empty()
                   ? H5Screate(H5S_SCALAR)
                   : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(dcpl.get(), false);
  if (!options.chunk.empty()) {
    std::vector<hsize_t> chunk(options.chunk.begin(), options.chunk.end());
    H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data());
    if (options.gzip_level > 0)
      H5Pset_deflate(dcpl.get(), static_cast<unsigned>(options.gzip_level));
  }
  Handle ds(H5Dcreate2(id_, key.c_str(), FileType(type), space.get(), H5P_DEFAULT, dcpl.get(),
                       H5P_DEFAULT));
  if (!ds.ok()) ThrowInputError(path_, key, "a new dataset", LastError());
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  if (data && n > 0 && H5Dwrite(ds.get(), MemType(type), H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
    ThrowInputError(path_, key, "a complete write", LastError());
  }
}

namespace {
// A hyperslab of rows [row0, row0 + rows) of `space`; returns its shape.
std::vector<hsize_t> SelectRows(hid_t space, int64_t row0, int64_t rows, const std::string& path,
                                const std::string& key) {
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> dims(rank > 0 ? rank : 0);
  if (rank > 0) H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  if (rank < 1 || row0 < 0 || rows < 0 || static_cast<hsize_t>(row0 + rows) > dims[0]) {
    ThrowInputError(path, key, "rows " + std::to_string(row0) + ".." + std::to_string(row0 + rows),
                    "a dataset of " + std::to_string(rank < 1 ? 0 : dims[0]) + " rows");
  }
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = static_cast<hsize_t>(row0);
  count[0] = static_cast<hsize_t>(rows);
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  return count;
}
}  // namespace

std::vector<uint8_t> File::ReadUint8Rows(const std::string& key, int64_t row0, int64_t rows) const {
  QuietErrors();
  const DatasetInfo info = Info(key);
  if (!info.numeric) ThrowInputError(path_, key, "a numeric dataset", info.dtype);
  Handle ds(H5Dopen2(id_, key.c_str(), H5P_DEFAULT));
  Handle space(H5Dget_space(ds.get()));
  const std::vector<hsize_t> count = SelectRows(space.get(), row0, rows, path_, key);
  hsize_t n = 1;
  for (hsize_t c : count) n *= c;
  std::vector<uint8_t> out(n);
  if (n == 0) return out;
  Handle mem(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr));
  if (H5Dread(ds.get(), H5T_NATIVE_UINT8, mem.get(), space.get(), H5P_DEFAULT, out.data()) < 0) {
    ThrowInputError(path_, key, "a readable dataset", LastError() + " (truncated or corrupt?)");
  }
  return out;
}

void File::WriteRows(const std::string& key, int64_t row0, int64_t rows, Type type,
                     const void* data) {
  QuietErrors();
  Handle ds(H5Dopen2(id_, key.c_str(), H5P_DEFAULT));
  if (!ds.ok()) ThrowInputError(path_, key, "an existing dataset", LastError());
  Handle space(H5Dget_space(ds.get()));
  const std::vector<hsize_t> count = SelectRows(space.get(), row0, rows, path_, key);
  Handle mem(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr));
  if (rows > 0 &&
      H5Dwrite(ds.get(), MemType(type), mem.get(), space.get(), H5P_DEFAULT, data) < 0) {
    ThrowInputError(path_, key, "a complete write", LastError());
  }
}

namespace {

// Variable-length UTF-8 C string type (caller closes).
hid_t VarStringType() {
  const hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, H5T_VARIABLE);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return t;
}

}  // namespace

void File::WriteStrings(const std::string& key, const std::vector<std::string>& values) {
  QuietErrors();
  const size_t slash = key.rfind('/');
  if (slash != std::string::npos) EnsureGroup(key.substr(0, slash));
  const hsize_t n = values.size();
  Handle space(H5Screate_simple(1, &n, nullptr));
  Handle type(VarStringType());
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(dcpl.get(), false);
  Handle ds(
      H5Dcreate2(id_, key.c_str(), type.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!ds.ok()) ThrowInputError(path_, key, "a new string dataset", LastError());
  std::vector<const char*> ptrs;
  ptrs.reserve(values.size());
  for (const auto& v : values) ptrs.push_back(v.c_str());
  if (n > 0 && H5Dwrite(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()) < 0) {
    ThrowInputError(path_, key, "a complete write", LastError());
  }
}

void File::WriteString(const std::string& key, const std::string& value) {
  QuietErrors();
  const size_t slash = key.rfind('/');
  if (slash != std::string::npos) EnsureGroup(key.substr(0, slash));
  Handle space(H5Screate(H5S_SCALAR));
  Handle type(VarStringType());
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(dcpl.get(), false);
  Handle ds(
      H5Dcreate2(id_, key.c_str(), type.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!ds.ok()) ThrowInputError(path_, key, "a new string dataset", LastError());
  const char* ptr = value.c_str();
  if (H5Dwrite(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &ptr) < 0) {
    ThrowInputError(path_, key, "a complete write", LastError());
  }
}

std::vector<std::string> File::ReadStrings(const std::string& key) const {
  QuietErrors();
  const DatasetInfo info = Info(key);
  if (info.dtype != "string") ThrowInputError(path_, key, "a string dataset", info.dtype);
  if (info.shape.size() > 1) {
    ThrowInputError(path_, key, "a scalar or 1-D string dataset", ShapeString(info.shape));
  }
  CheckDeclaredSize(info, static_cast<int64_t>(sizeof(char*)), path_, key);
  const size_t n = static_cast<size_t>(info.NumElements());
  std::vector<std::string> out;
  if (n == 0) return out;
  Handle ds(H5Dopen2(id_, key.c_str(), H5P_DEFAULT));
  Handle file_type(H5Dget_type(ds.get()));
  Handle space(H5Dget_space(ds.get()));
  if (H5Tis_variable_str(file_type.get()) > 0) {
    Handle mem(VarStringType());
    std::vector<char*> ptrs(n, nullptr);
    if (H5Dread(ds.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()) < 0) {
      ThrowInputError(path_, key, "a readable string dataset", LastError());
    }
    for (char* p : ptrs) out.emplace_back(p ? p : "");
    H5Dvlen_reclaim(mem.get(), space.get(), H5P_DEFAULT, ptrs.data());
  } else {
    const size_t width = H5Tget_size(file_type.get());
    Handle mem(H5Tcopy(H5T_C_S1));
    H5Tset_size(mem.get(), width);
    std::vector<char> buf(n * width);
    if (H5Dread(ds.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0) {
      ThrowInputError(path_, key, "a readable string dataset", LastError());
    }
    for (size_t i = 0; i < n; ++i) {
      const char* p = buf.data() + i * width;
      out.emplace_back(p, strnlen(p, width));
    }
  }
  return out;
}

std::string File::ReadString(const std::string& key) const {
  const auto v = ReadStrings(key);
  if (v.size() != 1) {
    ThrowInputError(path_, key, "one string", std::to_string(v.size()) + " strings");
  }
  return v[0];
}

}  // namespace idm::h5
