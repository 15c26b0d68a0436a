// Data set import/export: MATLAB .mat through MATIO and the issmpc CSV long table. MATIO is used only
// in this file; no public header exposes it.
#include <dlfcn.h>
#include <matio.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/text.h"
#include "mat_inspect.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

constexpr Split kAllSplits[] = {Split::kTrain, Split::kValidation, Split::kTest};

void AppendDouble(std::string* out, double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Locale-independent, whole-field number parsing; accepts "nan", "inf" (reported later as non-finite).
bool ParseDouble(std::string_view s, double* v) {
  s = Trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  if (r.ec == std::errc::result_out_of_range) {
    // from_chars leaves *v unchanged on overflow/underflow; treat overflow as ±Inf like strtod would.
    *v = (s.front() == '-') ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    return r.ptr == s.data() + s.size();
  }
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool ParseIndex(std::string_view s, long* v) {
  s = Trim(s);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && *v >= 0;
}

std::vector<std::string_view> SplitFields(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  size_t start = 0;
  while (true) {
    const size_t pos = line.find(sep, start);
    if (pos == std::string_view::npos) {
      out.push_back(Trim(line.substr(start)));
      return out;
    }
    out.push_back(Trim(line.substr(start, pos - start)));
    start = pos + 1;
  }
}

std::string NonFiniteName(double v) { return std::isnan(v) ? "NaN" : (v > 0 ? "+Inf" : "-Inf"); }

void CheckReadableFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("cannot read " + path + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError("cannot read " + path + ": it is a folder, not a file");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw InputError("cannot read " + path + ": permission denied or unreadable");
}

// u range of the training split (used when a file gives no U_min/U_max).
void TrainingInputRange(const Dataset& d, Eigen::VectorXd* lo, Eigen::VectorXd* hi) {
  const SplitSummary s = Summarize(d.train);
  *lo = s.u_min;
  *hi = s.u_max;
}

// Sets the normalisation from what the file gave (any of the four may be absent) and fills the rest
// as LoadDataset documents: u from the training input's range, y fitted on the training output.
void SetNormalization(Dataset* d, const std::string& path, std::optional<Eigen::VectorXd> u_min,
                      std::optional<Eigen::VectorXd> u_max, std::optional<Eigen::VectorXd> y_min,
                      std::optional<Eigen::VectorXd> y_max, const char* u_names, const char* y_names) {
  const bool u_from_file = u_min.has_value();
  if (!u_from_file) TrainingInputRange(*d, &u_min.emplace(), &u_max.emplace());
  try {
    d->FitNormalization(*u_min, *u_max);
  } catch (const InputError& e) {
    if (!y_min || std::string(e.what()).find("output normalisation") == std::string::npos) {
      throw InputError(path + ": " + e.what() +
                       (u_from_file ? std::string(" (from ") + u_names + ")"
                                    : std::string(" (") + u_names + " not given: taken from the training input)"));
    }
    // The training output is unusable for fitting, but the file gives the y range explicitly.
    d->normalization.u_min = *u_min;
    d->normalization.u_max = *u_max;
  }
  if (y_min) {
    d->normalization.y_min = *y_min;
    d->normalization.y_max = *y_max;
    for (Eigen::Index i = 0; i < y_min->size(); ++i) {
      if (!std::isfinite((*y_min)(i)) || !std::isfinite((*y_max)(i)) || !((*y_max)(i) > (*y_min)(i))) {
        throw InputError(path + ": output range [" + FormatDouble((*y_min)(i)) + ", " + FormatDouble((*y_max)(i)) +
                         "] from " + y_names + " is not a finite interval with max > min");
      }
    }
  }
}

// A normalisation range worth writing: one finite interval with max > min per channel. Anything else
// is left out of the file, so the loader derives it from the data instead of refusing the file.
bool UsableRange(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, int channels) {
  if (lo.size() != channels || hi.size() != channels) return false;
  for (int i = 0; i < channels; ++i) {
    if (!std::isfinite(lo(i)) || !std::isfinite(hi(i)) || !(hi(i) > lo(i))) return false;
  }
  return true;
}

// ================================ MATLAB .mat (MATIO) ===========================================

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

// MATIO keeps global state (the log callback) and HDF5 is built without thread safety, so .mat files
// are read and written one at a time.
std::mutex g_matio_mutex;

void InitMatio() {
  static std::once_flag once;
  std::call_once(once, [] { Mat_LogInitFunc("issmpc", &MatioLogToBuffer); });
  g_matio_message.clear();
}

std::string MatioDetail() { return g_matio_message.empty() ? std::string() : "; MATIO: " + g_matio_message; }

[[noreturn]] void ThrowCorrupt(const std::string& path, const std::string& detail) {
  throw InputError(path + ": not a MATLAB .mat file or corrupt (" + detail + MatioDetail() + ")");
}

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
using MatFile = std::unique_ptr<mat_t, MatCloser>;
using MatVar = std::unique_ptr<matvar_t, MatVarFreer>;

enum class MatKind { kV5, kV73 };

// zlib, for checking compressed MAT elements. MATIO inflates only as many bytes as a variable needs and
// never reaches the end of the stream, where zlib verifies the Adler-32 checksum, so damaged compressed
// data can decode into plausible garbage numbers without any error. Inflating each element to its end
// first turns that into a clear "corrupt" error. zlib is already loaded as a dependency of MATIO; it is
// looked up at run time so the framework does not need a link dependency of its own. If it cannot be
// found the check is skipped (MATIO still reads the file).
struct ZlibApi {
  int (*inflate_init)(z_streamp, const char*, int) = nullptr;
  int (*inflate)(z_streamp, int) = nullptr;
  int (*inflate_end)(z_streamp) = nullptr;
  bool ok() const { return inflate_init && inflate && inflate_end; }
};

const ZlibApi& Zlib() {
  static const ZlibApi api = [] {
    ZlibApi a;
    void* h = ::dlopen("libz.so.1", RTLD_LAZY | RTLD_NOLOAD);
    if (h == nullptr) h = ::dlopen("libz.so.1", RTLD_LAZY);
    if (h == nullptr) return a;
    a.inflate_init = reinterpret_cast<int (*)(z_streamp, const char*, int)>(::dlsym(h, "inflateInit_"));
    a.inflate = reinterpret_cast<int (*)(z_streamp, int)>(::dlsym(h, "inflate"));
    a.inflate_end = reinterpret_cast<int (*)(z_streamp)>(::dlsym(h, "inflateEnd"));
    return a;
  }();
  return api;
}

// The variable name inside the first bytes of an inflated miMATRIX element ("" if it cannot be found):
// tag, array flags (16 bytes), dimensions, then the name, each element possibly in the 4-byte small
// format.
std::string MatrixNameOf(const std::vector<unsigned char>& head, bool swap) {
  auto u32 = [&](size_t at) -> std::uint32_t {
    const unsigned char* p = head.data() + at;
    return swap ? (std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3])
                : (std::uint32_t(p[3]) << 24 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[1]) << 8 | p[0]);
  };
  size_t at = 8 + 16;  // matrix tag, array flags
  for (int element = 0; element < 2; ++element) {
    if (at + 8 > head.size()) return {};
    const std::uint32_t first = u32(at);
    size_t data_at, nbytes, next;
    if (first >> 16 != 0) {  // small element: size in the upper half, data in the next 4 bytes
      nbytes = first >> 16;
      data_at = at + 4;
      next = at + 8;
    } else {
      nbytes = u32(at + 4);
      data_at = at + 8;
      next = data_at + (nbytes + 7) / 8 * 8;
    }
    if (element == 1) {
      if (data_at + nbytes > head.size() || nbytes > 63) return {};
      std::string name(reinterpret_cast<const char*>(head.data() + data_at), nbytes);
      for (char c : name)
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') return {};
      return name;
    }
    at = next;
  }
  return {};
}

// The sub-elements of a miMATRIX body (the bytes after its 8-byte tag) each fit inside it, and so on
// inside nested miMATRIX sub-elements (cells, structs); empty string when they do, else what is wrong.
// MATIO allocates what a sub-element's tag claims before it reads it, so a tag claiming more than the
// enclosing element holds is a multi-gigabyte allocation (a fuzzing finding).
std::string CheckMatrixBody(const unsigned char* p, std::uintmax_t n, bool swap, int depth) {
  if (depth > 16) return "variables nested more than 16 levels deep";
  auto u32 = [&](std::uintmax_t at) -> std::uint32_t {
    const unsigned char* q = p + at;
    return swap ? (std::uint32_t(q[0]) << 24 | std::uint32_t(q[1]) << 16 | std::uint32_t(q[2]) << 8 | q[3])
                : (std::uint32_t(q[3]) << 24 | std::uint32_t(q[2]) << 16 | std::uint32_t(q[1]) << 8 | q[0]);
  };
  constexpr std::uint32_t kMiMatrix = 14;
  std::uintmax_t at = 0;
  while (at + 8 <= n) {
    const std::uint32_t first = u32(at);
    if (first >> 16 != 0) {  // small element: 4 bytes of data in the tag's second half
      if ((first >> 16) > 4) return "a small data element claims " + std::to_string(first >> 16) + " bytes (at most 4)";
      at += 8;
      continue;
    }
    const std::uint32_t nbytes = u32(at + 4);
    if (nbytes > n - at - 8) {
      return "a data element claims " + std::to_string(nbytes) + " bytes but its variable holds only " +
             std::to_string(n - at - 8) + " more";
    }
    if (first == kMiMatrix) {
      std::string inner = CheckMatrixBody(p + at + 8, nbytes, swap, depth + 1);
      if (!inner.empty()) return inner;
    }
    at += 8 + (std::uintmax_t{nbytes} + 7) / 8 * 8;
  }
  return {};
}

// Most bytes a compressed variable may inflate to: 32 million doubles (a data set's signal is a column
// of them). Beyond it the file is refused before MATIO allocates (a zip bomb would exhaust memory).
constexpr std::size_t kMaxInflatedBytes = std::size_t{256} << 20;

// What the inflated bytes of a compressed element hold: one miMATRIX element whose tag's byte count
// fits in them and whose sub-elements fit inside it (CheckMatrixBody); empty string when they do.
std::string CheckInflatedMatrix(const std::vector<unsigned char>& v, bool swap) {
  constexpr std::uint32_t kMiMatrix = 14;
  if (v.size() < 8) return "the inflated variable is shorter than a data element tag";
  auto u32 = [&](std::size_t at) -> std::uint32_t {
    const unsigned char* q = v.data() + at;
    return swap ? (std::uint32_t(q[0]) << 24 | std::uint32_t(q[1]) << 16 | std::uint32_t(q[2]) << 8 | q[3])
                : (std::uint32_t(q[3]) << 24 | std::uint32_t(q[2]) << 16 | std::uint32_t(q[1]) << 8 | q[0]);
  };
  if (u32(0) != kMiMatrix)
    return "the inflated variable is not a matrix (data element type " + std::to_string(u32(0)) + ")";
  const std::uint32_t nbytes = u32(4);
  if (nbytes > v.size() - 8) {
    return "the inflated variable claims " + std::to_string(nbytes) + " bytes but holds " +
           std::to_string(v.size() - 8);
  }
  return CheckMatrixBody(v.data() + 8, nbytes, swap, 0);
}

// Inflates one compressed element to its end; empty string when it is intact, else what is wrong.
// `name` receives the variable's name when the start of the stream is readable.
std::string CheckCompressedElement(const std::vector<unsigned char>& data, bool swap, std::string* name) {
  const ZlibApi& z = Zlib();
  if (!z.ok()) return {};
  z_stream strm{};
  if (z.inflate_init(&strm, ZLIB_VERSION, static_cast<int>(sizeof(z_stream))) != Z_OK) return {};
  std::vector<unsigned char> out(1 << 16), inflated;
  strm.next_in = const_cast<unsigned char*>(data.data());
  strm.avail_in = static_cast<uInt>(data.size());
  int rc = Z_OK;
  bool too_large = false;
  while (rc == Z_OK) {
    strm.next_out = out.data();
    strm.avail_out = static_cast<uInt>(out.size());
    rc = z.inflate(&strm, Z_NO_FLUSH);
    const std::size_t got = out.size() - strm.avail_out;
    if (inflated.size() + got > kMaxInflatedBytes) {
      too_large = true;
      break;
    }
    inflated.insert(inflated.end(), out.begin(), out.begin() + static_cast<std::ptrdiff_t>(got));
    if (rc == Z_BUF_ERROR && strm.avail_in == 0) break;  // input used up before the stream's end
  }
  *name = MatrixNameOf(std::vector<unsigned char>(
                           inflated.begin(),
                           inflated.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(256, inflated.size()))),
                       swap);
  std::string error;
  if (too_large) {
    error =
        "it inflates to more than " + std::to_string(kMaxInflatedBytes >> 20) + " MiB, the most a variable may hold";
  } else if (rc != Z_STREAM_END) {
    error = rc == Z_DATA_ERROR ? std::string("damaged compressed data: ") + (strm.msg ? strm.msg : "inflate error")
                               : std::string("compressed data ends before the end of its stream");
  } else {
    error = CheckInflatedMatrix(inflated, swap);
  }
  z.inflate_end(&strm);
  return error;
}

// Checks the 128-byte MAT header and, for v5, walks the top-level data elements (8-byte tag: type and
// byte count) to the end of the file, inflating compressed ones to check their checksum. MATIO reads a
// truncated v5 file without noticing that the last element is cut short, so the walk is what makes
// "truncated" a clear error and keeps MATIO away from element sizes that point past the end of the
// file. Sets the number of top-level elements.
MatKind InspectMatFile(const std::string& path, size_t* num_elements) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw InputError("cannot read " + path + ": " + ec.message());
  if (size == 0) ThrowCorrupt(path, "the file is empty");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read " + path + ": permission denied or unreadable");
  unsigned char header[128];
  if (size < sizeof(header) || !in.read(reinterpret_cast<char*>(header), sizeof(header))) {
    ThrowCorrupt(path, "shorter than the 128-byte MAT header");
  }
  bool swap;
  if (header[126] == 'I' && header[127] == 'M') {
    swap = false;  // written little-endian
  } else if (header[126] == 'M' && header[127] == 'I') {
    swap = true;
  } else {
    ThrowCorrupt(path, "no MAT v5/v7.3 header");
  }
  auto u16 = [&](const unsigned char* p) -> unsigned {
    return swap ? (unsigned(p[0]) << 8 | p[1]) : (unsigned(p[1]) << 8 | p[0]);
  };
  auto u32 = [&](const unsigned char* p) -> std::uint32_t {
    return swap ? (std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3])
                : (std::uint32_t(p[3]) << 24 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[1]) << 8 | p[0]);
  };
  const unsigned version = u16(header + 124);
  if (version == 0x0200) return MatKind::kV73;  // HDF5 after a 512-byte user block; MATIO/HDF5 check it
  if (version != 0x0100)
    ThrowCorrupt(
        path, "unknown MAT version 0x" + [&] {
          char b[8];
          std::snprintf(b, sizeof(b), "%04x", version);
          return std::string(b);
        }());
  constexpr std::uint32_t kMiMatrix = 14, kMiCompressed = 15;
  std::uintmax_t offset = sizeof(header);
  size_t count = 0;
  while (size - offset >= 8) {
    unsigned char tag[8];
    in.seekg(static_cast<std::streamoff>(offset));
    if (!in.read(reinterpret_cast<char*>(tag), sizeof(tag))) ThrowCorrupt(path, "read error");
    const std::uint32_t type = u32(tag), nbytes = u32(tag + 4);
    if (type != kMiMatrix && type != kMiCompressed) {
      ThrowCorrupt(path, "unexpected data element type " + std::to_string(type) + " at byte " + std::to_string(offset));
    }
    std::uintmax_t next = offset + 8 + nbytes;
    if (next > size) {
      ThrowCorrupt(path, "truncated: variable " + std::to_string(count + 1) + " at byte " + std::to_string(offset) +
                             " needs " + std::to_string(nbytes + 8) + " bytes but the file ends after " +
                             std::to_string(size - offset));
    }
    if (type == kMiCompressed) {
      std::vector<unsigned char> data(nbytes);
      if (nbytes > 0 && !in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(nbytes))) {
        ThrowCorrupt(path, "read error");
      }
      std::string name;
      const std::string problem = CheckCompressedElement(data, swap, &name);
      if (!problem.empty()) {
        ThrowCorrupt(path, "variable " + (name.empty() ? std::string() : "'" + name + "' (") + "number " +
                               std::to_string(count + 1) + " at byte " + std::to_string(offset) +
                               (name.empty() ? "" : ")") + ": " + problem);
      }
    }
    if (type == kMiMatrix) {
      std::vector<unsigned char> body(nbytes);
      if (nbytes > 0 && !in.read(reinterpret_cast<char*>(body.data()), static_cast<std::streamsize>(nbytes))) {
        ThrowCorrupt(path, "read error");
      }
      const std::string problem = CheckMatrixBody(body.data(), nbytes, swap, 0);
      if (!problem.empty()) {
        ThrowCorrupt(path, "variable number " + std::to_string(count + 1) + " at byte " + std::to_string(offset) +
                               ": " + problem);
      }
      next = std::min<std::uintmax_t>(size, (next + 7) / 8 * 8);
    }
    offset = next;
    ++count;
  }
  if (offset < size) {
    ThrowCorrupt(path, "truncated: " + std::to_string(size - offset) + " stray bytes after variable " +
                           std::to_string(count) + ", too few for a data element tag");
  }
  *num_elements = count;
  return MatKind::kV5;
}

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

std::string DescribeVar(const matvar_t& v) {
  std::string dims;
  for (int i = 0; i < v.rank; ++i) dims += (i ? "×" : "") + std::to_string(v.dims ? v.dims[i] : 0);
  std::string s = dims.empty() ? std::string() : dims + " ";
  if (v.isComplex) s += "complex ";
  if (v.isLogical) s += "logical ";
  return s + MatClassName(v.class_type);
}

std::string Shape(const Eigen::MatrixXd& m) { return std::to_string(m.rows()) + "×" + std::to_string(m.cols()); }

class MatReader {
 public:
  MatReader(const std::string& path, mat_t* mat, std::set<std::string> names)
      : path_(path), mat_(mat), names_(std::move(names)) {}

  bool Has(const std::string& name) const { return names_.count(name) > 0; }

  /// A real double T × E matrix, or nullopt when the variable is absent.
  std::optional<Eigen::MatrixXd> Matrix(const std::string& name) {
    if (!Has(name)) return std::nullopt;
    g_matio_message.clear();
    MatVar var(Mat_VarRead(mat_, name.c_str()));
    if (!var) ThrowCorrupt(path_, "variable '" + name + "' cannot be read");
    if (var->class_type != MAT_C_DOUBLE || var->isComplex || var->isLogical || var->rank != 2 || var->dims == nullptr) {
      throw InputError(path_ + ": variable '" + name + "' must be a real double matrix (it is " + DescribeVar(*var) +
                       ")");
    }
    const size_t rows = var->dims[0], cols = var->dims[1];
    if (cols != 0 && rows > std::numeric_limits<size_t>::max() / 8 / cols) {
      ThrowCorrupt(path_, "variable '" + name + "' has impossible dimensions");
    }
    const size_t n = rows * cols;
    if (n > 0 && (var->data == nullptr || var->data_size != static_cast<int>(sizeof(double)) ||
                  var->nbytes < n * sizeof(double))) {
      ThrowCorrupt(path_, "variable '" + name + "' has no data");
    }
    Eigen::MatrixXd m(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
    if (n > 0) m = Eigen::Map<const Eigen::MatrixXd>(static_cast<const double*>(var->data), m.rows(), m.cols());
    return m;
  }

  std::optional<double> Scalar(const std::string& name) {
    const std::optional<Eigen::MatrixXd> m = Matrix(name);
    if (!m) return std::nullopt;
    if (m->rows() != 1 || m->cols() != 1) {
      throw InputError(path_ + ": variable '" + name + "' must be a scalar (it is " + Shape(*m) + ")");
    }
    return (*m)(0, 0);
  }

  /// A pair of scalars that must come together (U_min/U_max, Y_min/Y_max).
  void Range(const std::string& lo_name, const std::string& hi_name, std::optional<Eigen::VectorXd>* lo,
             std::optional<Eigen::VectorXd>* hi) {
    if (Has(lo_name) != Has(hi_name)) {
      const std::string& present = Has(lo_name) ? lo_name : hi_name;
      const std::string& absent = Has(lo_name) ? hi_name : lo_name;
      throw InputError(path_ + ": variable '" + present + "' is present but '" + absent +
                       "' is missing (give both or neither)");
    }
    if (!Has(lo_name)) return;
    *lo = Eigen::VectorXd::Constant(1, *Scalar(lo_name));
    *hi = Eigen::VectorXd::Constant(1, *Scalar(hi_name));
  }

 private:
  const std::string& path_;
  mat_t* mat_;
  std::set<std::string> names_;
};

Dataset LoadMat(const std::string& path, const DatasetImportOptions& options) {
  const std::lock_guard<std::mutex> lock(g_matio_mutex);
  InitMatio();
  CheckReadableFile(path);
  size_t num_elements = 0;
  const MatKind kind = InspectMatFile(path, &num_elements);
  MatFile mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!mat) ThrowCorrupt(path, "MATIO cannot open it");

  // The variable directory, read once (Mat_VarRead then finds each variable by name).
  std::set<std::string> names;
  size_t listed = 0;
  Mat_Rewind(mat.get());
  while (true) {
    MatVar info(Mat_VarReadNextInfo(mat.get()));
    if (!info) break;
    if (info->name != nullptr) names.insert(info->name);
    ++listed;
  }
  // A v7.3 file is HDF5: when HDF5 cannot open it, it reports errors (routed to our log callback) while
  // MATIO still hands back an empty directory. (Errors with a non-empty directory may be MATIO probing
  // for optional attributes, so they do not count.)
  if (kind == MatKind::kV73 && listed == 0 && !g_matio_message.empty()) ThrowCorrupt(path, "HDF5 cannot read it");
  if (kind == MatKind::kV5 && listed < num_elements) {
    ThrowCorrupt(path,
                 "variable " + std::to_string(listed + 1) + " of " + std::to_string(num_elements) + " cannot be read");
  }
  Mat_Rewind(mat.get());

  static const char* const kRequired[] = {"U_train", "Y_train", "U_val", "Y_val", "U_test", "Y_test"};
  for (const char* name : kRequired) {
    if (names.count(name) == 0) {
      throw InputError(path + ": variable '" + name +
                       "' is missing (a data set file needs U_train, Y_train, U_val, Y_val, U_test, Y_test)");
    }
  }

  MatReader reader(path, mat.get(), names);
  Dataset d;
  d.input_names = {options.input_name};
  d.output_names = {options.output_name};
  d.sample_time_s = reader.Scalar("Ts").value_or(options.sample_time_s);
  for (Split s : kAllSplits) {
    const std::string suffix = MatSuffix(s);
    const std::string u_name = "U_" + suffix, y_name = "Y_" + suffix, c_name = "Y_" + suffix + "_clean";
    const Eigen::MatrixXd u = *reader.Matrix(u_name);
    const Eigen::MatrixXd y = *reader.Matrix(y_name);
    const std::optional<Eigen::MatrixXd> clean = reader.Matrix(c_name);
    if (u.cols() != y.cols()) {
      throw InputError(path + ": " + u_name + " is " + Shape(u) + " but " + y_name + " is " + Shape(y) +
                       " (T × E, one column per experiment: the number of columns must match)");
    }
    if (clean && (clean->rows() != y.rows() || clean->cols() != y.cols())) {
      throw InputError(path + ": " + c_name + " is " + Shape(*clean) + " but " + y_name + " is " + Shape(y) +
                       " (they must have the same size)");
    }
    std::vector<Experiment>& experiments = d.split(s);
    experiments.resize(static_cast<size_t>(u.cols()));
    for (Eigen::Index e = 0; e < u.cols(); ++e) {
      experiments[e].u = u.col(e);
      experiments[e].y = y.col(e);
      if (clean) experiments[e].y_clean = clean->col(e);
    }
  }
  // Validates before the normalisation is fitted, so NaN/Inf are reported with the variable name.
  d.Validate(path);

  std::optional<Eigen::VectorXd> u_min, u_max, y_min, y_max;
  reader.Range("U_min", "U_max", &u_min, &u_max);
  reader.Range("Y_min", "Y_max", &y_min, &y_max);
  SetNormalization(&d, path, u_min, u_max, y_min, y_max, "U_min/U_max", "Y_min/Y_max");
  return d;
}

// Builds the T × E matrix of one split; all experiments must have the same length.
Eigen::MatrixXd SplitMatrix(const std::vector<Experiment>& experiments, Split s, const std::string& path,
                            const Eigen::MatrixXd Experiment::*member) {
  const Eigen::Index t = experiments.front().num_samples();
  Eigen::MatrixXd m(t, static_cast<Eigen::Index>(experiments.size()));
  for (size_t e = 0; e < experiments.size(); ++e) {
    const Eigen::MatrixXd& v = experiments[e].*member;
    if (v.rows() != t) {
      throw InputError(path + ": the " + std::string(ToString(s)) + " experiments have different lengths (" +
                       std::to_string(t) + " and " + std::to_string(v.rows()) +
                       " samples), which a .mat T × E matrix cannot hold; save as .csv instead");
    }
    m.col(static_cast<Eigen::Index>(e)) = v.col(0);
  }
  return m;
}

void SaveMat(const Dataset& d, const std::string& path) {
  const std::lock_guard<std::mutex> lock(g_matio_mutex);
  InitMatio();
  if (d.num_inputs() != 1 || d.num_outputs() != 1) {
    throw InputError(path + ": .mat export supports one input and one output (this data set has " +
                     std::to_string(d.num_inputs()) + " inputs and " + std::to_string(d.num_outputs()) +
                     " outputs); save as .csv instead");
  }
  // Everything is assembled before the file is created, so a refusal leaves nothing behind.
  std::vector<std::pair<std::string, Eigen::MatrixXd>> vars;
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    const std::string suffix = MatSuffix(s);
    vars.emplace_back("U_" + suffix, SplitMatrix(ex, s, path, &Experiment::u));
    vars.emplace_back("Y_" + suffix, SplitMatrix(ex, s, path, &Experiment::y));
  }
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    const bool all_clean = std::all_of(ex.begin(), ex.end(), [](const Experiment& e) { return e.has_clean_output(); });
    if (all_clean)
      vars.emplace_back("Y_" + std::string(MatSuffix(s)) + "_clean", SplitMatrix(ex, s, path, &Experiment::y_clean));
  }
  const Normalization& n = d.normalization;
  auto scalar = [](double v) { return Eigen::MatrixXd::Constant(1, 1, v); };
  if (UsableRange(n.u_min, n.u_max, 1)) {
    vars.emplace_back("U_min", scalar(n.u_min(0)));
    vars.emplace_back("U_max", scalar(n.u_max(0)));
  }
  if (UsableRange(n.y_min, n.y_max, 1)) {
    vars.emplace_back("Y_min", scalar(n.y_min(0)));
    vars.emplace_back("Y_max", scalar(n.y_max(0)));
  }
  vars.emplace_back("Ts", scalar(d.sample_time_s));

  const std::string tmp = TempPathFor(path);
  mat_t* mat = Mat_CreateVer(tmp.c_str(), nullptr, MAT_FT_MAT5);
  if (mat == nullptr) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot write " + path + ": cannot create " + tmp + MatioDetail());
  }
  for (auto& [name, m] : vars) {
    size_t dims[2] = {static_cast<size_t>(m.rows()), static_cast<size_t>(m.cols())};
    MatVar var(Mat_VarCreate(name.c_str(), MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, m.data(), MAT_F_DONT_COPY_DATA));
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

// ================================ CSV ============================================================

constexpr const char* kCsvMagic = "# issmpc dataset v1";
constexpr const char* kFixedColumns[] = {"split", "experiment", "k", "t_s"};

bool ValidCsvName(const std::string& name) {
  if (name.empty()) return false;
  for (unsigned char c : name) {
    if (c <= ' ' || c == ',' || c == '=' || c == '#' || c == '"' || c == '\'' || c == 0x7f) return false;
  }
  return true;
}

std::string CommentList(const Eigen::VectorXd& v) {
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    AppendDouble(&s, v(i));
  }
  return s;
}

void SaveCsv(const Dataset& d, const std::string& path) {
  // Column names must survive the trip through the header and the comment line unquoted.
  std::vector<std::string> columns(std::begin(kFixedColumns), std::end(kFixedColumns));
  bool any_clean = false;
  for (Split s : kAllSplits)
    for (const Experiment& e : d.split(s)) any_clean = any_clean || e.has_clean_output();
  for (const std::string& n : d.input_names) columns.push_back(n);
  for (const std::string& n : d.output_names) columns.push_back(n);
  if (any_clean)
    for (const std::string& n : d.output_names) columns.push_back(n + "_clean");
  std::set<std::string> seen;
  for (size_t i = 0; i < columns.size(); ++i) {
    if (i >= 4 && !ValidCsvName(columns[i])) {
      throw InputError(path + ": cannot write the variable name '" + columns[i] +
                       "' to CSV (names must be non-empty, without spaces, commas, '=', '#' or quotes)");
    }
    if (!seen.insert(columns[i]).second) {
      throw InputError(path + ": the CSV column name '" + columns[i] +
                       "' would appear twice (input and output names must be distinct and differ from "
                       "split, experiment, k, t_s)");
    }
  }

  std::string out;
  out += kCsvMagic;
  out += " inputs=" + Join(d.input_names, ",") + " outputs=" + Join(d.output_names, ",");
  out += " sample_time_s=" + FormatDouble(d.sample_time_s);
  const Normalization& n = d.normalization;
  if (UsableRange(n.u_min, n.u_max, d.num_inputs())) {
    out += " u_min=" + CommentList(n.u_min) + " u_max=" + CommentList(n.u_max);
  }
  if (UsableRange(n.y_min, n.y_max, d.num_outputs())) {
    out += " y_min=" + CommentList(n.y_min) + " y_max=" + CommentList(n.y_max);
  }
  out += '\n';
  out += Join(columns, ",");
  out += '\n';
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    for (size_t e = 0; e < ex.size(); ++e) {
      const Experiment& x = ex[e];
      const std::string prefix = std::string(ToString(s)) + "," + std::to_string(e) + ",";
      const bool clean = x.has_clean_output();
      for (Eigen::Index k = 0; k < x.u.rows(); ++k) {
        out += prefix;
        out += std::to_string(k);
        out += ',';
        AppendDouble(&out, static_cast<double>(k) * d.sample_time_s);
        for (Eigen::Index j = 0; j < x.u.cols(); ++j) {
          out += ',';
          AppendDouble(&out, x.u(k, j));
        }
        for (Eigen::Index j = 0; j < x.y.cols(); ++j) {
          out += ',';
          AppendDouble(&out, x.y(k, j));
        }
        if (any_clean) {
          for (int j = 0; j < d.num_outputs(); ++j) {
            out += ',';
            if (clean) AppendDouble(&out, x.y_clean(k, j));
          }
        }
        out += '\n';
      }
    }
  }
  WriteFileAtomic(path, out);
}

// Rows of the experiment being read, row-major, turned into an Experiment when the block ends.
struct CsvBlock {
  bool active = false;
  Split split = Split::kTrain;
  long experiment = -1;
  long next_k = 0;
  long first_line = 0;
  int clean_state = -1;  // -1 unknown, 0 absent, 1 present
  std::vector<double> u, y, c;
};

class CsvReader {
 public:
  CsvReader(const std::string& path, const DatasetImportOptions& options) : path_(path), options_(options) {}

  Dataset Read() {
    const std::string text = ReadFile(path_);
    if (text.empty()) {
      throw InputError(path_ + ": the file is empty (expected a first line '" + std::string(kCsvMagic) +
                       " inputs=<names> outputs=<names> ...' and a header line)");
    }
    size_t pos = 0;
    long line_no = 0;
    bool have_comment = false, have_header = false;
    while (pos < text.size()) {
      size_t end = text.find('\n', pos);
      if (end == std::string::npos) end = text.size();
      std::string_view line(text.data() + pos, end - pos);
      pos = end + 1;
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (!have_comment) {
        ParseComment(line, line_no);
        have_comment = true;
        continue;
      }
      if (Trim(line).empty() || line.front() == '#') continue;
      if (!have_header) {
        ParseHeader(line, line_no);
        have_header = true;
        continue;
      }
      ParseRow(line, line_no);
    }
    if (!have_header) {
      throw InputError(path_ + ": no header line (expected '" + ExpectedHeader() + "' after line 1)");
    }
    FinishBlock();
    dataset_.Validate(path_);
    SetNormalization(&dataset_, path_, u_min_, u_max_, y_min_, y_max_, "u_min/u_max on line 1",
                     "y_min/y_max on line 1");
    return std::move(dataset_);
  }

 private:
  [[noreturn]] void Fail(long line, const std::string& message) const {
    throw InputError(path_ + ":" + std::to_string(line) + ": " + PrintableText(message));
  }

  std::string ExpectedHeader() const {
    std::vector<std::string> cols(std::begin(kFixedColumns), std::end(kFixedColumns));
    for (const auto& n : dataset_.input_names) cols.push_back(n);
    for (const auto& n : dataset_.output_names) cols.push_back(n);
    std::string s = Join(cols, ",");
    std::vector<std::string> clean;
    for (const auto& n : dataset_.output_names) clean.push_back(n + "_clean");
    if (!clean.empty()) s += "[," + Join(clean, ",") + "]";
    return s;
  }

  std::vector<std::string> NameList(std::string_view value, long line, const std::string& key) const {
    std::vector<std::string> names;
    for (std::string_view f : SplitFields(value, ',')) {
      std::string n(f);
      if (!ValidCsvName(n)) Fail(line, key + "=" + std::string(value) + ": '" + n + "' is not a valid name");
      names.push_back(n);
    }
    return names;
  }

  Eigen::VectorXd NumberList(std::string_view value, long line, const std::string& key, size_t expected,
                             const char* what) const {
    const std::vector<std::string_view> fields = SplitFields(value, ',');
    if (fields.size() != expected) {
      Fail(line, key + " has " + std::to_string(fields.size()) + " values but there " +
                     (expected == 1 ? "is 1 " : "are " + std::to_string(expected) + " ") + what +
                     (expected == 1 ? "" : "s"));
    }
    Eigen::VectorXd v(static_cast<Eigen::Index>(expected));
    for (size_t i = 0; i < expected; ++i) {
      if (!ParseDouble(fields[i], &v(static_cast<Eigen::Index>(i))) || !std::isfinite(v(i))) {
        Fail(line, key + ": '" + std::string(fields[i]) + "' is not a finite number");
      }
    }
    return v;
  }

  void ParseComment(std::string_view line, long line_no) {
    const std::string_view magic(kCsvMagic);
    if (line.substr(0, magic.size()) != magic ||
        (line.size() > magic.size() && line[magic.size()] != ' ' && line[magic.size()] != '\t')) {
      const std::string prefix = "# issmpc dataset ";
      if (line.substr(0, prefix.size()) == prefix) {
        Fail(line_no, "unsupported format version in '" + std::string(line.substr(0, 40)) + "' (this build reads v1)");
      }
      Fail(line_no, "expected the first line '" + std::string(kCsvMagic) +
                        " inputs=<names> outputs=<names> [sample_time_s=..] [u_min=.. u_max=..] [y_min=.. y_max=..]'"
                        " (found '" +
                        std::string(line.substr(0, 60)) + "')");
    }
    std::map<std::string, std::string> kv;
    std::istringstream tokens{std::string(line.substr(magic.size()))};
    std::string tok;
    while (tokens >> tok) {
      const size_t eq = tok.find('=');
      if (eq == std::string::npos || eq == 0) Fail(line_no, "'" + tok + "' is not key=value");
      const std::string key = tok.substr(0, eq);
      static const std::set<std::string> kKnown = {"inputs", "outputs", "sample_time_s", "u_min",
                                                   "u_max",  "y_min",   "y_max"};
      if (kKnown.count(key) == 0) {
        Fail(line_no, "unknown key '" + key + "' (known: inputs, outputs, sample_time_s, u_min, u_max, y_min, y_max)");
      }
      if (!kv.emplace(key, tok.substr(eq + 1)).second) Fail(line_no, "key '" + key + "' given twice");
    }
    if (kv.count("inputs") == 0 || kv.count("outputs") == 0) {
      Fail(line_no, std::string("the first line must name the ") + (kv.count("inputs") ? "outputs" : "inputs") +
                        " (e.g. '" + kCsvMagic + " inputs=q3 outputs=pH sample_time_s=10')");
    }
    dataset_.input_names = NameList(kv["inputs"], line_no, "inputs");
    dataset_.output_names = NameList(kv["outputs"], line_no, "outputs");
    dataset_.sample_time_s = options_.sample_time_s;
    if (kv.count("sample_time_s")) {
      double ts;
      if (!ParseDouble(kv["sample_time_s"], &ts) || !std::isfinite(ts) || !(ts > 0)) {
        Fail(line_no, "sample_time_s=" + kv["sample_time_s"] + " is not a positive number");
      }
      dataset_.sample_time_s = ts;
    }
    const size_t n_u = dataset_.input_names.size(), n_y = dataset_.output_names.size();
    for (const char* pair : {"u", "y"}) {
      const std::string lo = std::string(pair) + "_min", hi = std::string(pair) + "_max";
      if (kv.count(lo) != kv.count(hi)) {
        Fail(line_no, (kv.count(lo) ? lo : hi) + " is given but " + (kv.count(lo) ? hi : lo) +
                          " is missing (give both or neither)");
      }
      if (!kv.count(lo)) continue;
      const bool is_u = pair[0] == 'u';
      const size_t n = is_u ? n_u : n_y;
      const char* what = is_u ? "input" : "output";
      (is_u ? u_min_ : y_min_) = NumberList(kv[lo], line_no, lo, n, what);
      (is_u ? u_max_ : y_max_) = NumberList(kv[hi], line_no, hi, n, what);
    }
  }

  void ParseHeader(std::string_view line, long line_no) {
    const std::vector<std::string_view> cols = SplitFields(line, ',');
    header_line_ = line_no;
    for (size_t i = 0; i < 4; ++i) {
      if (i >= cols.size() || cols[i] != kFixedColumns[i]) {
        Fail(line_no, "the header must start with 'split,experiment,k,t_s' (expected '" + ExpectedHeader() +
                          "', found '" + std::string(line.substr(0, 80)) + "')");
      }
    }
    std::map<std::string, std::pair<int, int>> known;  // name → (kind 0=u 1=y 2=clean, channel)
    for (size_t j = 0; j < dataset_.input_names.size(); ++j) known[dataset_.input_names[j]] = {0, int(j)};
    for (size_t j = 0; j < dataset_.output_names.size(); ++j) {
      known[dataset_.output_names[j]] = {1, int(j)};
      known[dataset_.output_names[j] + "_clean"] = {2, int(j)};
    }
    if (known.size() != 2 * dataset_.output_names.size() + dataset_.input_names.size()) {
      Fail(1, "input and output names must be distinct (inputs=" + Join(dataset_.input_names, ",") +
                  " outputs=" + Join(dataset_.output_names, ",") + ")");
    }
    std::set<std::string> seen;
    int clean_count = 0;
    for (size_t i = 4; i < cols.size(); ++i) {
      const std::string name(cols[i]);
      const auto it = known.find(name);
      if (it == known.end()) {
        Fail(line_no, "unknown column '" + name + "' (line 1 names inputs=" + Join(dataset_.input_names, ",") +
                          " outputs=" + Join(dataset_.output_names, ",") + "; expected '" + ExpectedHeader() + "')");
      }
      if (!seen.insert(name).second) Fail(line_no, "column '" + name + "' appears twice");
      columns_.push_back({name, it->second.first, it->second.second});
      clean_count += it->second.first == 2;
    }
    for (const auto& n : dataset_.input_names)
      if (!seen.count(n)) Fail(line_no, "missing column '" + n + "' (expected '" + ExpectedHeader() + "')");
    for (const auto& n : dataset_.output_names)
      if (!seen.count(n)) Fail(line_no, "missing column '" + n + "' (expected '" + ExpectedHeader() + "')");
    has_clean_ = clean_count > 0;
    if (has_clean_ && clean_count != int(dataset_.output_names.size())) {
      for (const auto& n : dataset_.output_names) {
        if (!seen.count(n + "_clean")) {
          Fail(line_no, "missing column '" + n + "_clean' (give a _clean column for every output or for none)");
        }
      }
    }
    num_columns_ = cols.size();
  }

  void FinishBlock() {
    if (!block_.active) return;
    const Eigen::Index t = block_.next_k;
    const Eigen::Index n_u = dataset_.num_inputs(), n_y = dataset_.num_outputs();
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Experiment x;
    x.u = Eigen::Map<const RowMajor>(block_.u.data(), t, n_u);
    x.y = Eigen::Map<const RowMajor>(block_.y.data(), t, n_y);
    if (block_.clean_state == 1) x.y_clean = Eigen::Map<const RowMajor>(block_.c.data(), t, n_y);
    dataset_.split(block_.split).push_back(std::move(x));
    block_ = CsvBlock();
  }

  void ParseRow(std::string_view line, long line_no) {
    const std::vector<std::string_view> f = SplitFields(line, ',');
    if (f.size() != num_columns_) {
      Fail(line_no, std::to_string(f.size()) + " fields but the header (line " + std::to_string(header_line_) +
                        ") has " + std::to_string(num_columns_) + " columns");
    }
    Split split;
    if (f[0] == "train") {
      split = Split::kTrain;
    } else if (f[0] == "validation") {
      split = Split::kValidation;
    } else if (f[0] == "test") {
      split = Split::kTest;
    } else {
      Fail(line_no, "unknown split '" + std::string(f[0]) + "' (allowed: train, validation, test)");
    }
    long experiment, k;
    if (!ParseIndex(f[1], &experiment)) {
      Fail(line_no, "column 'experiment': '" + std::string(f[1]) + "' is not a non-negative integer");
    }
    if (!ParseIndex(f[2], &k)) Fail(line_no, "column 'k': '" + std::string(f[2]) + "' is not a non-negative integer");
    double t_s;
    if (!ParseDouble(f[3], &t_s)) Fail(line_no, "column 't_s': '" + std::string(f[3]) + "' is not a number");

    const std::string where = std::string(ToString(split)) + " experiment " + std::to_string(experiment);
    if (!block_.active || block_.split != split || block_.experiment != experiment) {
      FinishBlock();
      const long count = static_cast<long>(dataset_.split(split).size());
      if (experiment < count) {
        Fail(line_no, where + " appears again (the rows of an experiment must be contiguous)");
      }
      if (experiment > count) {
        Fail(line_no, where + " follows " +
                          (count == 0 ? std::string("no earlier ") + ToString(split) + " experiment"
                                      : "experiment " + std::to_string(count - 1)) +
                          " (the experiments of a split must be numbered 0, 1, 2, ... in file order)");
      }
      if (k != 0) {
        Fail(line_no,
             where + " starts at k = " + std::to_string(k) + " (k must count 0, 1, 2, ... within an experiment)");
      }
      block_.active = true;
      block_.split = split;
      block_.experiment = experiment;
      block_.first_line = line_no;
    } else if (k != block_.next_k) {
      Fail(line_no, "k = " + std::to_string(k) + " after k = " + std::to_string(block_.next_k - 1) + " in " + where +
                        " (k must count 0, 1, 2, ... without gaps)");
    }
    const size_t n_u = dataset_.input_names.size(), n_y = dataset_.output_names.size();
    const size_t base_u = block_.u.size(), base_y = block_.y.size();
    block_.u.resize(base_u + n_u);
    block_.y.resize(base_y + n_y);
    int clean_here = -1;
    if (has_clean_) block_.c.resize(base_y + n_y);
    for (size_t i = 4; i < f.size(); ++i) {
      const Column& col = columns_[i - 4];
      if (col.kind == 2) {
        const int present = f[i].empty() ? 0 : 1;
        if (clean_here >= 0 && present != clean_here) {
          Fail(line_no, "the _clean columns must all be given or all be empty on a row");
        }
        clean_here = present;
        if (!present) continue;
      }
      double v;
      if (!ParseDouble(f[i], &v)) {
        Fail(line_no, "column '" + col.name + "': '" + std::string(f[i]) + "' is not a number");
      }
      if (!std::isfinite(v)) {
        Fail(line_no,
             "column '" + col.name + "' is " + NonFiniteName(v) + " (" + where + ", k = " + std::to_string(k) + ")");
      }
      (col.kind == 0   ? block_.u[base_u + col.channel]
       : col.kind == 1 ? block_.y[base_y + col.channel]
                       : block_.c[base_y + col.channel]) = v;
    }
    if (has_clean_) {
      if (block_.clean_state >= 0 && clean_here != block_.clean_state) {
        Fail(line_no, std::string("the _clean columns are ") + (clean_here ? "given" : "empty") + " but " +
                          (block_.clean_state ? "given" : "empty") + " on line " + std::to_string(block_.first_line) +
                          " of " + where + " (give them on every row of an experiment or on none)");
      }
      block_.clean_state = clean_here;
    }
    block_.next_k = k + 1;
  }

  struct Column {
    std::string name;
    int kind;  // 0 input, 1 output, 2 clean output
    int channel;
  };

  const std::string& path_;
  const DatasetImportOptions& options_;
  Dataset dataset_;
  std::optional<Eigen::VectorXd> u_min_, u_max_, y_min_, y_max_;
  std::vector<Column> columns_;
  size_t num_columns_ = 0;
  long header_line_ = 0;
  bool has_clean_ = false;
  CsvBlock block_;
};

enum class Format { kMat, kCsv };

Format FormatOf(const std::string& path) {
  const std::string ext = Lower(fs::path(path).extension().string());
  if (ext == ".mat") return Format::kMat;
  if (ext == ".csv") return Format::kCsv;
  throw InputError(path + ": unknown data set file type " +
                   (ext.empty() ? std::string("(no extension)") : "'" + ext + "'") + " (allowed: .mat, .csv)");
}

}  // namespace

Dataset LoadDataset(const std::string& path, const DatasetImportOptions& options) {
  switch (FormatOf(path)) {
    case Format::kMat:
      return LoadMat(path, options);
    case Format::kCsv:
      return CsvReader(path, options).Read();
  }
  throw std::logic_error("unreachable");
}

namespace internal {
void CheckMatFileStructure(const std::string& path) {
  InitMatio();
  CheckReadableFile(path);
  size_t num_elements = 0;
  InspectMatFile(path, &num_elements);
}
}  // namespace internal

void SaveDataset(const Dataset& dataset, const std::string& path) {
  const Format format = FormatOf(path);
  // A file the loader would refuse is not worth writing.
  dataset.Validate(path);
  switch (format) {
    case Format::kMat:
      SaveMat(dataset, path);
      return;
    case Format::kCsv:
      SaveCsv(dataset, path);
      return;
  }
}

}  // namespace issmpc
