// The structural check of .mat files (framework/src/data/mat_inspect.h) on files built byte by byte
// as the MAT-File Format (MathWorks, "MAT-File Format", level 5) lays them out: a 128-byte header (116
// bytes of text, an 8-byte subsystem offset, the version 0x0100 and the byte-order mark "IM"), then data
// elements, each an 8-byte tag (type, byte count) and its data; miMATRIX = 14 holds a variable,
// miCOMPRESSED = 15 a zlib stream of one miMATRIX element. What the check must say for a file made for
// something else, or cut or damaged, is the message of docs/errors.md.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "mat_inspect.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {

constexpr std::uint32_t kMiInt8 = 1, kMiInt32 = 5, kMiUint32 = 6, kMiDouble = 9, kMiMatrix = 14, kMiCompressed = 15;

// A 32-bit word in the file's byte order.
std::string Word(std::uint32_t v, bool big_endian) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[big_endian ? 3 - i : i] = static_cast<char>((v >> (8 * i)) & 0xff);
  return s;
}

std::string Header(unsigned version = 0x0100, bool big_endian = false) {
  std::string h = "MATLAB 5.0 MAT-file, written by the issmpc inspector test";
  h.resize(116, ' ');
  h += std::string(8, '\0');
  const char v[2] = {static_cast<char>(version & 0xff), static_cast<char>(version >> 8)};
  h += big_endian ? std::string{v[1], v[0]} : std::string{v[0], v[1]};
  return h + (big_endian ? "MI" : "IM");
}

// A data element: tag and data, padded to 8 bytes unless `pad` is false (compressed elements are not).
std::string Element(std::uint32_t type, const std::string& data, bool big_endian = false, bool pad = true) {
  std::string e = Word(type, big_endian) + Word(static_cast<std::uint32_t>(data.size()), big_endian) + data;
  if (pad) e.resize((e.size() + 7) / 8 * 8, '\0');
  return e;
}

// A miMATRIX element as a variable starts: array flags (class double), dimensions 1 × 1 and the name,
// then `more`. Enough for the structural check, which looks at sizes, not at what the sub-elements mean.
std::string Matrix(const std::string& name, const std::string& more = "", bool big_endian = false) {
  const std::string flags = Element(kMiUint32, Word(6, big_endian) + Word(0, big_endian), big_endian);
  const std::string dims = Element(kMiInt32, Word(1, big_endian) + Word(1, big_endian), big_endian);
  return Element(kMiMatrix, flags + dims + Element(kMiInt8, name, big_endian) + more, big_endian);
}

std::string Compressed(const std::string& inflated) {
  uLongf n = compressBound(static_cast<uLong>(inflated.size()));
  std::string out(n, '\0');
  EXPECT_EQ(compress(reinterpret_cast<Bytef*>(out.data()), &n, reinterpret_cast<const Bytef*>(inflated.data()),
                     static_cast<uLong>(inflated.size())),
            Z_OK);
  out.resize(n);
  return out;
}

class MatInspect : public ::testing::Test {
 protected:
  void SetUp() override { path_ = test::TempDir("mat-inspect") + "/f.mat"; }
  // Writes `bytes` to the file and returns the inspector's message ("(accepted)" when it throws none).
  std::string Message(const std::string& bytes) {
    Write(bytes);
    try {
      InspectMatFile(path_);
    } catch (const InputError& e) {
      return e.what();
    }
    return "(accepted)";
  }
  MatLayout Layout(const std::string& bytes) {
    Write(bytes);
    return InspectMatFile(path_);
  }
  std::string Corrupt(const std::string& detail) const {
    return path_ + ": not a MATLAB .mat file or corrupt (" + detail + ")";
  }
  void Write(const std::string& bytes) const {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  std::string path_;
};

TEST_F(MatInspect, SaysWhatAFileMadeForSomethingElseIs) {
  EXPECT_EQ(Message(""), Corrupt("the file is empty"));
  // A PNG image: signature and the IHDR chunk, 33 bytes.
  EXPECT_EQ(Message(std::string("\x89PNG\r\n\x1a\n", 8) + std::string(25, '\x01')),
            Corrupt("shorter than the 128-byte MAT header"));
  // A data set written as CSV.
  std::string csv = "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10\nsplit,experiment,k,t_s,q3,pH\n";
  while (csv.size() < 200) csv += "train,0,0,0,15.6,7.03\n";
  EXPECT_EQ(Message(csv), Corrupt("no MAT v5/v7.3 header"));
  // An HDF5 file without the MAT user block: its signature is at byte 0, not a MAT header.
  EXPECT_EQ(Message(std::string("\x89HDF\r\n\x1a\n", 8) + std::string(504, '\0')), Corrupt("no MAT v5/v7.3 header"));
  // A MAT v4 file (no header: a 20-byte matrix header, the name, then the doubles).
  std::string v4 = Word(0, false) + Word(20, false) + Word(1, false) + Word(0, false) + Word(2, false) + "x";
  v4 += '\0';
  for (int k = 0; k < 20; ++k) v4 += std::string("\x00\x00\x00\x00\x00\x00\xf0\x3f", 8);  // 1.0
  EXPECT_EQ(Message(v4), Corrupt("no MAT v5/v7.3 header"));
  // A MAT header with a version this build does not know.
  EXPECT_EQ(Message(Header(0x0300)), Corrupt("unknown MAT version 0x0300"));
}

TEST_F(MatInspect, MissingFilesAndFoldersAreNotCorrupt) {
  const std::string dir = test::TempDir("mat-inspect-folder");
  std::filesystem::create_directories(dir + "/folder.mat");
  try {
    InspectMatFile(dir + "/nope.mat");
    ADD_FAILURE() << "a missing file was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "cannot read " + dir + "/nope.mat: no such file");
  }
  try {
    InspectMatFile(dir + "/folder.mat");
    ADD_FAILURE() << "a folder was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "cannot read " + dir + "/folder.mat: it is a folder, not a file");
  }
}

TEST_F(MatInspect, CountsTheVariablesInEitherByteOrder) {
  EXPECT_EQ(Layout(Header()).num_elements, 0u);  // a header alone is a file without variables
  for (bool big_endian : {false, true}) {
    SCOPED_TRACE(big_endian ? "big-endian" : "little-endian");
    const MatLayout layout =
        Layout(Header(0x0100, big_endian) + Matrix("a", "", big_endian) + Matrix("bb", "", big_endian) +
               Matrix("ccc", Element(kMiDouble, std::string(16, '\0'), big_endian), big_endian));
    EXPECT_EQ(layout.kind, MatKind::kV5);
    EXPECT_EQ(layout.num_elements, 3u);
  }
  // v7.3: the header, then HDF5, which the inspector leaves to HDF5.
  const MatLayout v73 = Layout(Header(0x0200) + std::string(512, '\x7f'));
  EXPECT_EQ(v73.kind, MatKind::kV73);
  EXPECT_EQ(v73.num_elements, 0u);
}

TEST_F(MatInspect, RefusesElementsThatDoNotFit) {
  EXPECT_EQ(Message(Header() + Element(kMiDouble, std::string(8, '\0'))),
            Corrupt("unexpected data element type 9 at byte 128"));
  EXPECT_EQ(Message(Header() + Word(kMiMatrix, false) + Word(1000, false) + std::string(16, '\0')),
            Corrupt("truncated: variable 1 at byte 128 needs 1008 bytes but the file ends after 24"));
  EXPECT_EQ(Message(Header() + Matrix("a") + std::string(5, '\0')),
            Corrupt("truncated: 5 stray bytes after variable 1, too few for a data element tag"));
  // Inside a variable: a sub-element claiming more than the variable holds, a small element (size in
  // the tag's upper half) claiming more than its 4 bytes.
  EXPECT_EQ(
      Message(Header() + Element(kMiMatrix, Word(kMiDouble, false) + Word(100, false) + std::string(8, '\0'))),
      Corrupt("variable number 1 at byte 128: a data element claims 100 bytes but its variable holds only 8 more"));
  EXPECT_EQ(Message(Header() + Element(kMiMatrix, Word(5u << 16 | kMiInt8, false) + "abcd")),
            Corrupt("variable number 1 at byte 128: a small data element claims 5 bytes (at most 4)"));
}

TEST_F(MatInspect, NestingIsBoundedAtSixteenLevels) {
  auto nested = [](int levels) {
    std::string m = Element(kMiMatrix, "");
    for (int i = 0; i < levels; ++i) m = Element(kMiMatrix, m);
    return Header() + m;
  };
  EXPECT_EQ(Message(nested(16)), "(accepted)");
  EXPECT_EQ(Message(nested(17)), Corrupt("variable number 1 at byte 128: variables nested more than 16 levels deep"));
}

TEST_F(MatInspect, InflatesCompressedVariablesToTheirEnd) {
  std::string numbers;
  for (int k = 0; k < 200; ++k) numbers += std::to_string(k * 7919 % 1013);
  const std::string variable = Matrix("signal", Element(kMiInt8, numbers));
  const std::string stream = Compressed(variable);
  EXPECT_EQ(Layout(Header() + Element(kMiCompressed, stream, false, false) + Matrix("b")).num_elements, 2u);

  // Cut short: the element's size agrees with the file, but the stream stops early.
  EXPECT_EQ(Message(Header() + Element(kMiCompressed, stream.substr(0, stream.size() - 20), false, false)),
            Corrupt("variable 'signal' (number 1 at byte 128): compressed data ends before the end of its stream"));
  // The last four bytes are the Adler-32 checksum of the inflated bytes (RFC 1950): one bit off is found.
  std::string damaged = stream;
  damaged.back() = static_cast<char>(damaged.back() ^ 0x01);
  EXPECT_EQ(Message(Header() + Element(kMiCompressed, damaged, false, false)),
            Corrupt("variable 'signal' (number 1 at byte 128): damaged compressed data: incorrect data check"));
  // Intact streams that do not hold one whole variable.
  EXPECT_EQ(
      Message(Header() + Element(kMiCompressed, Compressed(Element(kMiDouble, std::string(8, '\0'))), false, false)),
      Corrupt("variable number 1 at byte 128: the inflated variable is not a matrix (data element type 9)"));
  EXPECT_EQ(Message(Header() + Element(kMiCompressed,
                                       Compressed(Word(kMiMatrix, false) + Word(1000, false) + std::string(40, '\0')),
                                       false, false)),
            Corrupt("variable number 1 at byte 128: the inflated variable claims 1000 bytes but holds 40"));
}

}  // namespace
}  // namespace issmpc::internal
