// The MATIO wrapper (matio_file.h): the process-wide lock, MATIO's log routed into error messages,
// reading a .mat file's variables and writing a MAT v5 file atomically.
#include "matio_file.h"

#include <matio.h>

#include <algorithm>
#include <cstdio>
#include <limits>
#include <mutex>
#include <set>
#include <stdexcept>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "mat_inspect.h"

namespace issmpc::internal {
namespace {

// MATIO reports problems through a log callback (and, for v7.3 files, routes HDF5's error stack to it).
// Without a callback it prints nothing, but HDF5 would print its own stack to stderr, so we install
// one that keeps the last message for our error text instead.
thread_local std::string g_matio_message;

void MatioLogToBuffer(int log_level, char* message) {
  if ((log_level & (MATIO_LOG_LEVEL_ERROR | MATIO_LOG_LEVEL_CRITICAL)) && message != nullptr) {
    std::string m = message;
    // HDF5 errors arrive as several lines ("HDF5 error #002 in f()", "file : ...", "major: ...",
    // "minor: ..."); the minor line says what was wrong.
    const size_t minor = m.find("minor: ");
    if (minor != std::string::npos) m = "HDF5: " + m.substr(minor + 7);
    const size_t nl = m.find('\n');
    if (nl != std::string::npos) m.resize(nl);
    // Keep the last message: HDF5's stack is walked from the API call down to where the problem was
    // found, so the last entry is the most specific one.
    g_matio_message = m;
  }
}

// The lock every use of MATIO holds (matio_file.h says why).
std::mutex g_matio_mutex;

// Takes the lock, installs the log callback once and forgets the previous message.
std::unique_lock<std::mutex> LockMatio() {
  std::unique_lock<std::mutex> lock(g_matio_mutex);
  static std::once_flag once;
  std::call_once(once, [] { Mat_LogInitFunc("issmpc", &MatioLogToBuffer); });
  g_matio_message.clear();
  return lock;
}

std::string MatioDetail() { return g_matio_message.empty() ? std::string() : "; MATIO: " + g_matio_message; }

struct MatCloser {
  void operator()(mat_t* m) const {
    if (m != nullptr) Mat_Close(m);
  }
};
struct MatVarFreer {
  void operator()(matvar_t* v) const {
    if (v != nullptr) Mat_VarFree(v);
  }
};
using MatHandle = std::unique_ptr<mat_t, MatCloser>;
using MatVarHandle = std::unique_ptr<matvar_t, MatVarFreer>;

const char* MatClassName(matio_classes c) {
  switch (c) {
    case MAT_C_CELL:
      return "cell";
    case MAT_C_STRUCT:
      return "struct";
    case MAT_C_OBJECT:
      return "object";
    case MAT_C_CHAR:
      return "char";
    case MAT_C_SPARSE:
      return "sparse";
    case MAT_C_DOUBLE:
      return "double";
    case MAT_C_SINGLE:
      return "single";
    case MAT_C_INT8:
      return "int8";
    case MAT_C_UINT8:
      return "uint8";
    case MAT_C_INT16:
      return "int16";
    case MAT_C_UINT16:
      return "uint16";
    case MAT_C_INT32:
      return "int32";
    case MAT_C_UINT32:
      return "uint32";
    case MAT_C_INT64:
      return "int64";
    case MAT_C_UINT64:
      return "uint64";
    case MAT_C_FUNCTION:
      return "function";
    case MAT_C_OPAQUE:
      return "opaque";
    default:
      return "unknown class";
  }
}

MatVariable ToVariable(const matvar_t& v) {
  MatVariable out;
  out.class_name = MatClassName(v.class_type);
  out.is_double = v.class_type == MAT_C_DOUBLE;
  out.is_complex = v.isComplex != 0;
  out.is_logical = v.isLogical != 0;
  if (v.dims != nullptr && v.rank > 0) out.dims.assign(v.dims, v.dims + v.rank);
  out.has_data = v.data != nullptr;
  std::size_t n = 0;
  if (out.is_double && !out.is_complex && out.has_data && v.data_size == static_cast<int>(sizeof(double)) &&
      out.ElementCount(&n) && v.nbytes >= n * sizeof(double)) {
    const auto* p = static_cast<const double*>(v.data);
    out.values.assign(p, p + n);
  }
  return out;
}

}  // namespace

bool MatVariable::ElementCount(std::size_t* count) const {
  *count = 1;
  if (std::find(dims.begin(), dims.end(), std::size_t{0}) != dims.end()) {
    *count = 0;
    return true;
  }
  for (const std::size_t d : dims) {
    if (*count > std::numeric_limits<std::size_t>::max() / sizeof(double) / d) return false;
    *count *= d;
  }
  return true;
}

std::string MatVariable::Describe() const {
  std::string s;
  for (std::size_t i = 0; i < dims.size(); ++i) s += (i ? "×" : "") + std::to_string(dims[i]);
  if (!s.empty()) s += ' ';
  if (is_complex) s += "complex ";
  if (is_logical) s += "logical ";
  return s + class_name;
}

struct MatioReader::Impl {
  std::unique_lock<std::mutex> lock;  // first: taken before, released after everything below
  std::string path;
  MatHandle mat;
  std::vector<std::string> names;
  std::set<std::string> name_set;
};

MatioReader::MatioReader(const std::string& path) : impl_(std::make_unique<Impl>()) {
  impl_->lock = LockMatio();
  impl_->path = path;
  const MatLayout layout = InspectMatFile(path);
  impl_->mat.reset(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!impl_->mat) ThrowCorrupt("MATIO cannot open it");

  // The variable directory, read once (Mat_VarRead then finds each variable by name).
  size_t listed = 0;
  Mat_Rewind(impl_->mat.get());
  while (true) {
    MatVarHandle info(Mat_VarReadNextInfo(impl_->mat.get()));
    if (!info) break;
    if (info->name != nullptr) {
      impl_->names.emplace_back(info->name);
      impl_->name_set.insert(info->name);
    }
    ++listed;
  }
  // A v7.3 file is HDF5: when HDF5 cannot open it, it reports errors (routed to our log callback) while
  // MATIO still hands back an empty directory. (Errors with a non-empty directory may be MATIO probing
  // for optional attributes, so they do not count.)
  if (layout.kind == MatKind::kV73 && listed == 0 && !g_matio_message.empty()) ThrowCorrupt("HDF5 cannot read it");
  if (layout.kind == MatKind::kV5 && listed < layout.num_elements) {
    ThrowCorrupt("variable " + std::to_string(listed + 1) + " of " + std::to_string(layout.num_elements) +
                 " cannot be read");
  }
  Mat_Rewind(impl_->mat.get());
}

MatioReader::~MatioReader() = default;

const std::string& MatioReader::path() const { return impl_->path; }

const std::vector<std::string>& MatioReader::names() const { return impl_->names; }

bool MatioReader::Has(const std::string& name) const { return impl_->name_set.count(name) > 0; }

MatVariable MatioReader::Read(const std::string& name) {
  g_matio_message.clear();
  const MatVarHandle var(Mat_VarRead(impl_->mat.get(), name.c_str()));
  if (!var) ThrowCorrupt("variable '" + name + "' cannot be read");
  return ToVariable(*var);
}

void MatioReader::ThrowCorrupt(const std::string& detail) const {
  ThrowNotMatFile(impl_->path, detail + MatioDetail());
}

MatMatrix::MatMatrix(std::string variable_name, const Eigen::MatrixXd& m)
    : name(std::move(variable_name)),
      dims{static_cast<std::size_t>(m.rows()), static_cast<std::size_t>(m.cols())},
      values(m.data(), m.data() + m.size()) {}

MatMatrix::MatMatrix(std::string variable_name, std::vector<std::size_t> dimensions, std::vector<double> column_major)
    : name(std::move(variable_name)), dims(std::move(dimensions)), values(std::move(column_major)) {
  std::size_t n = 1;
  for (const std::size_t d : dims) n *= d;
  if (dims.size() < 2 || n != values.size()) {
    throw std::invalid_argument("MatMatrix '" + name + "': " + std::to_string(values.size()) + " values for " +
                                std::to_string(dims.size()) + " dimension(s) holding " + std::to_string(n));
  }
}

void WriteMatV5(const std::string& path, const std::vector<MatMatrix>& variables) {
  const std::unique_lock<std::mutex> lock = LockMatio();
  const std::string tmp = TempPathFor(path);
  mat_t* mat = Mat_CreateVer(tmp.c_str(), nullptr, MAT_FT_MAT5);
  if (mat == nullptr) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot write " + path + ": cannot create " + tmp + MatioDetail());
  }
  for (const MatMatrix& m : variables) {
    const std::string& name = m.name;
    std::vector<size_t> dims(m.dims.begin(), m.dims.end());
    // MAT_F_DONT_COPY_DATA: MATIO only reads the values while it writes them.
    MatVarHandle var(Mat_VarCreate(name.c_str(), MAT_C_DOUBLE, MAT_T_DOUBLE, static_cast<int>(dims.size()), dims.data(),
                                   const_cast<double*>(m.values.data()), MAT_F_DONT_COPY_DATA));
    if (!var || Mat_VarWrite(mat, var.get(), MAT_COMPRESSION_ZLIB) != 0) {
      Mat_Close(mat);
      std::remove(tmp.c_str());
      throw std::runtime_error("cannot write " + path + ": writing variable '" + name + "' failed" + MatioDetail());
    }
  }
  if (Mat_Close(mat) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot write " + path + ": closing " + tmp + " failed" + MatioDetail());
  }
  CommitTempFile(tmp, path);
}

}  // namespace issmpc::internal
