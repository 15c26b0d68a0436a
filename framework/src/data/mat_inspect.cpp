// The structural check of a MATLAB .mat file (mat_inspect.h): the 128-byte header and, for v5, a walk
// over the data elements, inflating the compressed ones with zlib.
#include "mat_inspect.h"

#include <dlfcn.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <system_error>
#include <vector>

#include "issmpc/error.h"

namespace issmpc::internal {
namespace {
namespace fs = std::filesystem;

// Data element types of the MAT v5 format.
constexpr std::uint32_t kMiMatrix = 14;
constexpr std::uint32_t kMiCompressed = 15;
constexpr std::size_t kHeaderBytes = 128;

std::uint32_t U32(const unsigned char* p, bool swap) {
  return swap ? (std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3])
              : (std::uint32_t(p[3]) << 24 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[1]) << 8 | p[0]);
}

unsigned U16(const unsigned char* p, bool swap) {
  return swap ? (unsigned(p[0]) << 8 | p[1]) : (unsigned(p[1]) << 8 | p[0]);
}

void CheckReadableFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("cannot read " + path + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError("cannot read " + path + ": it is a folder, not a file");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw InputError("cannot read " + path + ": permission denied or unreadable");
}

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
  size_t at = 8 + 16;  // matrix tag, array flags
  for (int element = 0; element < 2; ++element) {
    if (at + 8 > head.size()) return {};
    const std::uint32_t first = U32(head.data() + at, swap);
    size_t data_at, nbytes, next;
    if (first >> 16 != 0) {  // small element: size in the upper half, data in the next 4 bytes
      nbytes = first >> 16;
      data_at = at + 4;
      next = at + 8;
    } else {
      nbytes = U32(head.data() + at + 4, swap);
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
  std::uintmax_t at = 0;
  while (at + 8 <= n) {
    const std::uint32_t first = U32(p + at, swap);
    if (first >> 16 != 0) {  // small element: 4 bytes of data in the tag's second half
      if ((first >> 16) > 4) return "a small data element claims " + std::to_string(first >> 16) + " bytes (at most 4)";
      at += 8;
      continue;
    }
    const std::uint32_t nbytes = U32(p + at + 4, swap);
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
  if (v.size() < 8) return "the inflated variable is shorter than a data element tag";
  const std::uint32_t type = U32(v.data(), swap);
  if (type != kMiMatrix)
    return "the inflated variable is not a matrix (data element type " + std::to_string(type) + ")";
  const std::uint32_t nbytes = U32(v.data() + 4, swap);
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

// The 128-byte header says the byte order ("IM" as written little-endian, "MI" byte-swapped) and the
// version (0x0100: v5, 0x0200: v7.3).
struct MatHeader {
  bool swap = false;
  unsigned version = 0;
};

MatHeader ReadHeader(std::ifstream& in, std::uintmax_t size, const std::string& path) {
  unsigned char header[kHeaderBytes];
  if (size < sizeof(header) || !in.read(reinterpret_cast<char*>(header), sizeof(header))) {
    ThrowNotMatFile(path, "shorter than the 128-byte MAT header");
  }
  MatHeader h;
  if (header[126] == 'I' && header[127] == 'M') {
    h.swap = false;
  } else if (header[126] == 'M' && header[127] == 'I') {
    h.swap = true;
  } else {
    ThrowNotMatFile(path, "no MAT v5/v7.3 header");
  }
  h.version = U16(header + 124, h.swap);
  return h;
}

std::vector<unsigned char> ReadElementBody(std::ifstream& in, std::uint32_t nbytes, const std::string& path) {
  std::vector<unsigned char> body(nbytes);
  if (nbytes > 0 && !in.read(reinterpret_cast<char*>(body.data()), static_cast<std::streamsize>(nbytes))) {
    ThrowNotMatFile(path, "read error");
  }
  return body;
}

// Checks the top-level element number `index` (from 0) at byte `offset`: its type, that it fits in the
// file, and what it holds (a compressed one inflated to its end, a matrix walked). Returns the offset of
// the next element.
std::uintmax_t CheckTopLevelElement(std::ifstream& in, const std::string& path, std::uintmax_t offset,
                                    std::uintmax_t size, std::size_t index, bool swap) {
  unsigned char tag[8];
  in.seekg(static_cast<std::streamoff>(offset));
  if (!in.read(reinterpret_cast<char*>(tag), sizeof(tag))) ThrowNotMatFile(path, "read error");
  const std::uint32_t type = U32(tag, swap), nbytes = U32(tag + 4, swap);
  if (type != kMiMatrix && type != kMiCompressed) {
    ThrowNotMatFile(path,
                    "unexpected data element type " + std::to_string(type) + " at byte " + std::to_string(offset));
  }
  const std::uintmax_t next = offset + 8 + nbytes;
  if (next > size) {
    ThrowNotMatFile(path, "truncated: variable " + std::to_string(index + 1) + " at byte " + std::to_string(offset) +
                              " needs " + std::to_string(nbytes + 8) + " bytes but the file ends after " +
                              std::to_string(size - offset));
  }
  const std::vector<unsigned char> body = ReadElementBody(in, nbytes, path);
  if (type == kMiCompressed) {
    std::string name;
    const std::string problem = CheckCompressedElement(body, swap, &name);
    if (!problem.empty()) {
      ThrowNotMatFile(path, "variable " + (name.empty() ? std::string() : "'" + name + "' (") + "number " +
                                std::to_string(index + 1) + " at byte " + std::to_string(offset) +
                                (name.empty() ? "" : ")") + ": " + problem);
    }
    return next;
  }
  const std::string problem = CheckMatrixBody(body.data(), nbytes, swap, 0);
  if (!problem.empty()) {
    ThrowNotMatFile(
        path, "variable number " + std::to_string(index + 1) + " at byte " + std::to_string(offset) + ": " + problem);
  }
  return std::min<std::uintmax_t>(size, (next + 7) / 8 * 8);  // uncompressed elements end on 8 bytes
}

std::string Hex4(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof(b), "%04x", v);
  return b;
}

}  // namespace

void ThrowNotMatFile(const std::string& path, const std::string& detail) {
  throw InputError(path + ": not a MATLAB .mat file or corrupt (" + detail + ")");
}

// Walks the top-level data elements of a v5 file (8-byte tag: type and byte count) to the end of the
// file. MATIO reads a truncated v5 file without noticing that the last element is cut short, so the
// walk is what makes "truncated" a clear error and keeps MATIO away from element sizes that point past
// the end of the file.
MatLayout InspectMatFile(const std::string& path) {
  CheckReadableFile(path);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw InputError("cannot read " + path + ": " + ec.message());
  if (size == 0) ThrowNotMatFile(path, "the file is empty");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read " + path + ": permission denied or unreadable");
  const MatHeader header = ReadHeader(in, size, path);
  if (header.version == 0x0200) return {MatKind::kV73, 0};  // HDF5 after a 512-byte user block
  if (header.version != 0x0100) ThrowNotMatFile(path, "unknown MAT version 0x" + Hex4(header.version));
  std::uintmax_t offset = kHeaderBytes;
  std::size_t count = 0;
  while (size - offset >= 8) offset = CheckTopLevelElement(in, path, offset, size, count++, header.swap);
  if (offset < size) {
    ThrowNotMatFile(path, "truncated: " + std::to_string(size - offset) + " stray bytes after variable " +
                              std::to_string(count) + ", too few for a data element tag");
  }
  return {MatKind::kV5, count};
}

}  // namespace issmpc::internal
