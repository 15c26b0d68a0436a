// Data set import/export: CSV and MATLAB .mat round trips, and the loader's error messages for every
// kind of bad file. The .mat fixtures with missing variables, wrong types or bad values are written by
// a minimal MAT v5 writer below (uncompressed elements, as MATLAB writes with -nocompression), which
// also checks that the loader reads files MATIO did not write. Every fixture is made at run time.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/rng.h"
#include "issmpc/signals.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

#define EXPECT_CONTAINS(haystack, needle)                                                                       \
  do {                                                                                                          \
    const std::string h_ = (haystack);                                                                          \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'\nexpected: '" << (needle) << "'"; \
  } while (0)

// ---- fixtures -----------------------------------------------------------------------------------

// One experiment: an MPRS input and a first-order response with noise (values with full mantissas, so
// a lossy round trip would show).
Experiment MakeExperiment(int T, std::uint64_t stream, int n_u = 1, int n_y = 1, bool clean = true) {
  Rng rng(99, stream);
  MprsOptions o;
  o.level_min = Eigen::VectorXd::Constant(n_u, 12.5);
  o.level_max = Eigen::VectorXd::Constant(n_u, 17.0);
  o.hold_min_samples = 5;
  o.hold_max_samples = 20;
  Experiment e;
  e.u = MakeMprs(o, T, &rng);
  e.y.resize(T, n_y);
  Eigen::VectorXd state = Eigen::VectorXd::Constant(n_y, 7.0);
  for (int k = 0; k < T; ++k) {
    for (int j = 0; j < n_y; ++j) {
      state(j) = 0.9 * state(j) + 0.1 * (6.0 + 0.5 * (e.u(k, j % n_u) - 12.5));
      e.y(k, j) = state(j) + rng.Normal(0.0, 0.02);
    }
  }
  if (clean) e.y_clean = e.y + Eigen::MatrixXd::Constant(T, n_y, 1e-3 / 3.0);
  return e;
}

Dataset MakeDataset(int experiments_per_split = 1, bool clean = true) {
  Dataset d;
  d.sample_time_s = 10.0;
  d.input_names = {"q3"};
  d.output_names = {"pH"};
  std::uint64_t stream = 0;
  for (int e = 0; e < experiments_per_split; ++e) d.train.push_back(MakeExperiment(120, stream++, 1, 1, clean));
  for (int e = 0; e < experiments_per_split; ++e) d.validation.push_back(MakeExperiment(60, stream++, 1, 1, clean));
  for (int e = 0; e < experiments_per_split; ++e) d.test.push_back(MakeExperiment(50, stream++, 1, 1, clean));
  d.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  return d;
}

void ExpectSameDataset(const Dataset& a, const Dataset& b) {
  EXPECT_EQ(a.sample_time_s, b.sample_time_s);
  EXPECT_EQ(a.input_names, b.input_names);
  EXPECT_EQ(a.output_names, b.output_names);
  for (Split s : {Split::kTrain, Split::kValidation, Split::kTest}) {
    ASSERT_EQ(a.split(s).size(), b.split(s).size()) << ToString(s);
    for (size_t e = 0; e < a.split(s).size(); ++e) {
      const Experiment& x = a.split(s)[e];
      const Experiment& y = b.split(s)[e];
      SCOPED_TRACE(std::string(ToString(s)) + " experiment " + std::to_string(e));
      ASSERT_EQ(x.u.rows(), y.u.rows());
      ASSERT_EQ(x.u.cols(), y.u.cols());
      ASSERT_EQ(x.y.rows(), y.y.rows());
      ASSERT_EQ(x.y.cols(), y.y.cols());
      EXPECT_TRUE(x.u == y.u);  // exact, not approximate
      EXPECT_TRUE(x.y == y.y);
      ASSERT_EQ(x.has_clean_output(), y.has_clean_output());
      if (x.has_clean_output()) {
        EXPECT_TRUE(x.y_clean == y.y_clean);
      }
    }
  }
  const Normalization& n = a.normalization;
  const Normalization& m = b.normalization;
  EXPECT_TRUE(n.u_min == m.u_min);
  EXPECT_TRUE(n.u_max == m.u_max);
  EXPECT_TRUE(n.y_min == m.y_min);
  EXPECT_TRUE(n.y_max == m.y_max);
}

std::string LoadError(const std::string& path, const DatasetImportOptions& options = {}) {
  try {
    LoadDataset(path, options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

std::string SaveError(const Dataset& d, const std::string& path) {
  try {
    SaveDataset(d, path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Files in `dir` whose name starts with '.', i.e. temporaries left behind by an atomic write.
int TempFilesIn(const std::string& dir) {
  int n = 0;
  for (const auto& entry : fs::directory_iterator(dir)) n += entry.path().filename().string()[0] == '.';
  return n;
}

// A minimal MAT v5 writer (little-endian, uncompressed miMATRIX elements).
class MatV5Writer {
 public:
  MatV5Writer() {
    std::string text = "MATLAB 5.0 MAT-file, written by the issmpc test suite";
    text.resize(116, ' ');
    bytes_ = text + std::string(8, '\0');
    bytes_ += '\x00';
    bytes_ += '\x01';  // version 0x0100
    bytes_ += "IM";    // little-endian
  }
  void Double(const std::string& name, const Eigen::MatrixXd& m) {
    Matrix(name, kDoubleClass, 0, {static_cast<std::int32_t>(m.rows()), static_cast<std::int32_t>(m.cols())},
           Element(kMiDouble, m.data(), m.size() * 8));
  }
  void Scalar(const std::string& name, double v) { Double(name, Eigen::MatrixXd::Constant(1, 1, v)); }
  void Int32(const std::string& name, const std::vector<std::int32_t>& v) {
    Matrix(name, kInt32Class, 0, {static_cast<std::int32_t>(v.size()), 1}, Element(kMiInt32, v.data(), v.size() * 4));
  }
  void Complex(const std::string& name, const Eigen::MatrixXd& re) {
    Matrix(name, kDoubleClass, 0x08, {static_cast<std::int32_t>(re.rows()), static_cast<std::int32_t>(re.cols())},
           Element(kMiDouble, re.data(), re.size() * 8) + Element(kMiDouble, re.data(), re.size() * 8));
  }
  void Double3D(const std::string& name, int a, int b, int c) {
    const std::vector<double> v(static_cast<size_t>(a * b * c), 1.0);
    Matrix(name, kDoubleClass, 0, {a, b, c}, Element(kMiDouble, v.data(), v.size() * 8));
  }
  void Save(const std::string& path) const { WriteBytes(path, bytes_); }

 private:
  static constexpr std::uint32_t kMiInt8 = 1, kMiInt32 = 5, kMiUint32 = 6, kMiDouble = 9, kMiMatrix = 14;
  static constexpr std::uint8_t kDoubleClass = 6, kInt32Class = 12;

  static std::string U32(std::uint32_t v) {
    std::string s(4, '\0');
    for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((v >> (8 * i)) & 0xff);
    return s;
  }
  static std::string Element(std::uint32_t type, const void* data, size_t nbytes) {
    std::string s = U32(type) + U32(static_cast<std::uint32_t>(nbytes));
    s.append(static_cast<const char*>(data), nbytes);
    s.resize((s.size() + 7) / 8 * 8, '\0');
    return s;
  }
  void Matrix(const std::string& name, std::uint8_t cls, std::uint8_t flags, const std::vector<std::int32_t>& dims,
              const std::string& data) {
    const std::uint32_t flag_words[2] = {static_cast<std::uint32_t>(cls) | (static_cast<std::uint32_t>(flags) << 8), 0};
    std::string body = Element(kMiUint32, flag_words, 8);
    body += Element(kMiInt32, dims.data(), dims.size() * 4);
    body += Element(kMiInt8, name.data(), name.size());
    body += data;
    bytes_ += U32(kMiMatrix) + U32(static_cast<std::uint32_t>(body.size())) + body;
  }

  std::string bytes_;
};

// The six required variables of a SISO data set with T samples per split.
MatV5Writer RequiredVariables(int T = 10, const std::string& skip = "") {
  MatV5Writer w;
  Eigen::MatrixXd u(T, 1), y(T, 1);
  for (int k = 0; k < T; ++k) {
    u(k) = 13.0 + 0.25 * (k % 7);
    y(k) = 6.0 + 0.125 * (k % 5);
  }
  for (const char* s : {"train", "val", "test"}) {
    if (skip != std::string("U_") + s) w.Double(std::string("U_") + s, u);
    if (skip != std::string("Y_") + s) w.Double(std::string("Y_") + s, y);
  }
  return w;
}

// ---- round trips ---------------------------------------------------------------------------------

TEST(DatasetCsv, RoundTripIsExact) {
  const std::string dir = test::TempDir("csv-roundtrip");
  const Dataset d = MakeDataset(2);
  const std::string path = dir + "/data.csv";
  SaveDataset(d, path);
  ExpectSameDataset(d, LoadDataset(path));
  EXPECT_EQ(TempFilesIn(dir), 0);
  // The format as documented in dataset.h.
  std::ifstream in(path);
  std::string line1, line2, line3;
  std::getline(in, line1);
  std::getline(in, line2);
  std::getline(in, line3);
  EXPECT_EQ(line1.rfind("# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10 u_min=12.5 u_max=17 y_min=", 0), 0u)
      << line1;
  EXPECT_EQ(line2, "split,experiment,k,t_s,q3,pH,pH_clean");
  EXPECT_EQ(line3.rfind("train,0,0,0,", 0), 0u) << line3;
}

TEST(DatasetCsv, RoundTripMimoWithPartialCleanOutputAndUnequalLengths) {
  const std::string dir = test::TempDir("csv-mimo");
  Dataset d;
  d.sample_time_s = 0.1;
  d.input_names = {"q1", "q3"};
  d.output_names = {"pH", "h"};
  d.train = {MakeExperiment(80, 1, 2, 2, true), MakeExperiment(33, 2, 2, 2, false)};
  d.validation = {MakeExperiment(41, 3, 2, 2, false)};
  d.test = {MakeExperiment(7, 4, 2, 2, true), MakeExperiment(1, 5, 2, 2, true)};
  d.train[0].u(3, 1) = 1e-300;  // extreme magnitudes survive too
  d.train[0].y(4, 0) = -123456789.123456789;
  d.train[0].y(5, 1) = 5e-324;
  d.normalization.u_min = Eigen::Vector2d(12.5, 12.0);
  d.normalization.u_max = Eigen::Vector2d(17.0, 17.5);
  d.normalization.y_min = Eigen::Vector2d(1.0 / 3.0, 2.0);
  d.normalization.y_max = Eigen::Vector2d(9.2, 20.0);
  const std::string path = dir + "/mimo.CSV";  // the extension is case-insensitive
  SaveDataset(d, path);
  ExpectSameDataset(d, LoadDataset(path));
}

TEST(DatasetCsv, NormalisationAndSampleTimeDefaultsWhenTheCommentOmitsThem) {
  const std::string dir = test::TempDir("csv-defaults");
  const std::string path = dir + "/d.csv";
  WriteBytes(path,
             "# issmpc dataset v1 inputs=q3 outputs=pH\n"
             "split,experiment,k,t_s,pH,q3\n"  // columns may come in any order
             "train,0,0,0,6.5,13\ntrain,0,1,5,7.5,16\n"
             "validation,0,0,0,100,20\n"
             "test,0,0,0,7,15\n");
  DatasetImportOptions options;
  options.sample_time_s = 5.0;
  const Dataset d = LoadDataset(path, options);
  EXPECT_EQ(d.sample_time_s, 5.0);
  EXPECT_EQ(d.input_names, std::vector<std::string>{"q3"});
  EXPECT_EQ(d.output_names, std::vector<std::string>{"pH"});
  EXPECT_EQ(d.train[0].u(1, 0), 16.0);
  EXPECT_EQ(d.train[0].y(1, 0), 7.5);
  EXPECT_FALSE(d.train[0].has_clean_output());
  // u from the training input, y fitted on the training output only.
  EXPECT_EQ(d.normalization.u_min(0), 13.0);
  EXPECT_EQ(d.normalization.u_max(0), 16.0);
  EXPECT_EQ(d.normalization.y_min(0), 6.5);
  EXPECT_EQ(d.normalization.y_max(0), 7.5);
}

TEST(DatasetMat, RoundTripIsExact) {
  const std::string dir = test::TempDir("mat-roundtrip");
  const Dataset d = MakeDataset(3);
  const std::string path = dir + "/data.mat";
  SaveDataset(d, path);
  EXPECT_EQ(TempFilesIn(dir), 0);
  ExpectSameDataset(d, LoadDataset(path, {10.0, "q3", "pH"}));
}

TEST(DatasetMat, RoundTripWithoutCleanOutputAndOtherSampleTime) {
  const std::string dir = test::TempDir("mat-roundtrip2");
  Dataset d = MakeDataset(1, false);
  d.sample_time_s = 0.25;
  d.validation[0].y_clean = d.validation[0].y;  // only one split has it: written for that split only
  const std::string path = dir + "/data.mat";
  SaveDataset(d, path);
  DatasetImportOptions o;
  o.sample_time_s = 99.0;  // Ts in the file wins
  o.input_name = "q3";
  o.output_name = "pH";
  const Dataset r = LoadDataset(path, o);
  ExpectSameDataset(d, r);
  EXPECT_TRUE(r.validation[0].has_clean_output());
  EXPECT_FALSE(r.train[0].has_clean_output());
}

TEST(DatasetMat, ReadsUncompressedFilesAndAppliesDefaults) {
  const std::string dir = test::TempDir("mat-defaults");
  const std::string path = dir + "/plain.mat";
  RequiredVariables(10).Save(path);
  DatasetImportOptions o;
  o.sample_time_s = 2.0;
  o.input_name = "flow";
  o.output_name = "level";
  const Dataset d = LoadDataset(path, o);
  EXPECT_EQ(d.sample_time_s, 2.0);  // no Ts in the file
  EXPECT_EQ(d.input_names, std::vector<std::string>{"flow"});
  EXPECT_EQ(d.output_names, std::vector<std::string>{"level"});
  ASSERT_EQ(d.train.size(), 1u);
  EXPECT_EQ(d.train[0].num_samples(), 10);
  EXPECT_EQ(d.train[0].u(6, 0), 14.5);
  // No U_min/U_max: the training input's range; no Y_min/Y_max: fitted on the training output.
  EXPECT_EQ(d.normalization.u_min(0), 13.0);
  EXPECT_EQ(d.normalization.u_max(0), 14.5);
  EXPECT_EQ(d.normalization.y_min(0), 6.0);
  EXPECT_EQ(d.normalization.y_max(0), 6.5);

  MatV5Writer w = RequiredVariables(10);
  w.Scalar("U_min", 12.5);
  w.Scalar("U_max", 17.0);
  w.Scalar("Ts", 10.0);
  w.Save(path);
  const Dataset e = LoadDataset(path, o);
  EXPECT_EQ(e.sample_time_s, 10.0);
  EXPECT_EQ(e.normalization.u_min(0), 12.5);
  EXPECT_EQ(e.normalization.u_max(0), 17.0);
  EXPECT_EQ(e.normalization.y_min(0), 6.0);
}

TEST(DatasetMat, SeveralExperimentsPerSplitAreColumns) {
  const std::string dir = test::TempDir("mat-columns");
  const std::string path = dir + "/cols.mat";
  MatV5Writer w;
  Eigen::MatrixXd u(4, 3), y(4, 3);
  u << 13, 14, 15, 13.5, 14.5, 15.5, 13, 14, 15, 16, 16, 16;
  y = u / 2.0;
  for (const char* s : {"train", "val", "test"}) {
    w.Double(std::string("U_") + s, u);
    w.Double(std::string("Y_") + s, y);
  }
  w.Save(path);
  const Dataset d = LoadDataset(path);
  ASSERT_EQ(d.test.size(), 3u);
  EXPECT_EQ(d.test[1].u(1, 0), 14.5);
  EXPECT_EQ(d.test[2].y(3, 0), 8.0);
}

// ---- save errors ---------------------------------------------------------------------------------

TEST(DatasetSave, MatHoldsSeveralChannelsAndRefusesUnequalLengths) {
  const std::string dir = test::TempDir("mat-save-errors");
  Dataset mimo;
  mimo.input_names = {"q1", "q3"};
  mimo.output_names = {"pH"};
  mimo.train = {MakeExperiment(20, 1, 2, 1)};
  mimo.validation = {MakeExperiment(20, 2, 2, 1)};
  mimo.test = {MakeExperiment(20, 3, 2, 1)};
  mimo.FitNormalization(Eigen::Vector2d(0, 0), Eigen::Vector2d(30, 30));
  SaveDataset(mimo, dir + "/mimo.mat");  // two inputs: a T × E × 2 array per split
  const Dataset back = LoadDataset(dir + "/mimo.mat");
  EXPECT_EQ(back.input_names, (std::vector<std::string>{"u1", "u2"}));  // a .mat file holds no names
  EXPECT_EQ(back.train[0].u, mimo.train[0].u);
  EXPECT_EQ(back.test[0].y, mimo.test[0].y);

  Dataset d = MakeDataset(1);
  d.validation.push_back(MakeExperiment(61, 9));
  const std::string msg = SaveError(d, dir + "/unequal.mat");
  EXPECT_CONTAINS(msg, "the validation experiments have different lengths (60 and 61 samples)");
  EXPECT_CONTAINS(msg, "save as .csv");
  EXPECT_FALSE(fs::exists(dir + "/unequal.mat"));
  EXPECT_EQ(TempFilesIn(dir), 0);
  // CSV takes it.
  SaveDataset(d, dir + "/unequal.csv");
  ExpectSameDataset(d, LoadDataset(dir + "/unequal.csv"));
}

TEST(DatasetSave, RefusesInvalidDataSetsAndUnknownExtensions) {
  const std::string dir = test::TempDir("save-errors");
  Dataset d = MakeDataset(1);
  d.train[0].y(2, 0) = kNaN;
  EXPECT_CONTAINS(SaveError(d, dir + "/nan.csv"), "Y_train is NaN at sample 2");
  EXPECT_FALSE(fs::exists(dir + "/nan.csv"));
  EXPECT_CONTAINS(SaveError(MakeDataset(1), dir + "/d.txt"), "unknown data set file type '.txt' (allowed: .mat, .csv)");
  Dataset names = MakeDataset(1);
  names.output_names = {"p H"};
  EXPECT_CONTAINS(SaveError(names, dir + "/names.csv"), "cannot write the variable name 'p H' to CSV");
  names.output_names = {"q3"};
  EXPECT_CONTAINS(SaveError(names, dir + "/names.csv"), "column name 'q3' would appear twice");
}

TEST(DatasetSave, WithoutANormalisationTheLoaderDerivesIt) {
  const std::string dir = test::TempDir("save-no-normalization");
  Dataset d = MakeDataset(1);
  d.normalization = Normalization();              // never fitted
  d.normalization.y_min = Eigen::Vector2d(1, 2);  // and a y range of the wrong size
  for (const char* ext : {".csv", ".mat"}) {
    const std::string path = dir + "/d" + ext;
    SaveDataset(d, path);
    const Dataset r = LoadDataset(path, {10.0, "q3", "pH"});
    SCOPED_TRACE(ext);
    EXPECT_TRUE(r.normalization.valid());
    EXPECT_EQ(r.normalization.u_min(0), d.train[0].u.minCoeff());
    EXPECT_EQ(r.normalization.u_max(0), d.train[0].u.maxCoeff());
    EXPECT_EQ(r.normalization.y_max(0), d.train[0].y.maxCoeff());
  }
}

// ---- load errors: both formats --------------------------------------------------------------------

TEST(DatasetLoad, UnknownExtension) {
  EXPECT_CONTAINS(LoadError("/tmp/data.json"),
                  "/tmp/data.json: unknown data set file type '.json' (allowed: .mat, .csv)");
  EXPECT_CONTAINS(LoadError("/tmp/data"), "(no extension) (allowed: .mat, .csv)");
}

TEST(DatasetLoad, MissingFile) {
  const std::string dir = test::TempDir("missing");
  EXPECT_CONTAINS(LoadError(dir + "/nope.mat"), "cannot read " + dir + "/nope.mat: no such file");
  EXPECT_CONTAINS(LoadError(dir + "/nope.csv"), "cannot read " + dir + "/nope.csv: no such file");
  fs::create_directories(dir + "/folder.mat");
  EXPECT_CONTAINS(LoadError(dir + "/folder.mat"), "is a folder");
}

TEST(DatasetLoad, EmptyFile) {
  const std::string dir = test::TempDir("empty");
  WriteBytes(dir + "/e.mat", "");
  WriteBytes(dir + "/e.csv", "");
  EXPECT_CONTAINS(LoadError(dir + "/e.mat"), dir + "/e.mat: not a MATLAB .mat file or corrupt (the file is empty)");
  EXPECT_CONTAINS(LoadError(dir + "/e.csv"), dir + "/e.csv: the file is empty");
}

// ---- load errors: .mat ------------------------------------------------------------------------------

TEST(DatasetMatLoad, TruncatedFile) {
  const std::string dir = test::TempDir("mat-truncated");
  const std::string path = dir + "/t.mat";
  SaveDataset(MakeDataset(2), path);
  const std::string bytes = ReadBytes(path);
  ASSERT_GT(bytes.size(), 1000u);
  WriteBytes(path, bytes.substr(0, bytes.size() / 2));
  const std::string msg = LoadError(path);
  EXPECT_CONTAINS(msg, path + ": not a MATLAB .mat file or corrupt");
  EXPECT_CONTAINS(msg, "truncated");
  // Every cut point fails cleanly: inside the header, at element boundaries, one byte short.
  for (size_t cut :
       {size_t{1}, size_t{100}, size_t{129}, size_t{136}, bytes.size() / 3, bytes.size() - 9, bytes.size() - 1}) {
    WriteBytes(path, bytes.substr(0, cut));
    EXPECT_CONTAINS(LoadError(path), "not a MATLAB .mat file or corrupt");
  }
  // The 128-byte header alone is a valid MAT file without variables.
  WriteBytes(path, bytes.substr(0, 128));
  EXPECT_CONTAINS(LoadError(path), path + ": variable 'U_train' is missing");
}

TEST(DatasetMatLoad, NotAMatFile) {
  const std::string dir = test::TempDir("mat-garbage");
  const std::string path = dir + "/g.mat";
  WriteBytes(path, "split,experiment,k,t_s,u,y\ntrain,0,0,0,1,2\n");
  EXPECT_CONTAINS(LoadError(path), path + ": not a MATLAB .mat file or corrupt");
  std::string noise(4096, '\0');
  Rng rng(5);
  for (char& c : noise) c = static_cast<char>(rng.NextU64() & 0xff);
  WriteBytes(path, noise);
  EXPECT_CONTAINS(LoadError(path), path + ": not a MATLAB .mat file or corrupt");
}

TEST(DatasetMatLoad, CorruptBytes) {
  const std::string dir = test::TempDir("mat-corrupt");
  const std::string path = dir + "/c.mat";
  SaveDataset(MakeDataset(2), path);
  const std::string good = ReadBytes(path);
  // Overwriting the zlib stream of the first variable (bytes 128 + 8 onward) is detected.
  std::string bad = good;
  for (size_t i = 140; i < 400 && i < bad.size(); ++i) bad[i] = static_cast<char>(0xA5);
  WriteBytes(path, bad);
  EXPECT_CONTAINS(LoadError(path), path + ": not a MATLAB .mat file or corrupt");
  // One flipped bit deep inside the compressed numbers: found by the checksum.
  bad = good;
  bad[good.size() / 2] = static_cast<char>(bad[good.size() / 2] ^ 0x01);
  WriteBytes(path, bad);
  EXPECT_CONTAINS(LoadError(path), "damaged compressed data");
  // A broken element tag (a size far past the end of the file) is detected before MATIO sees it.
  bad = good;
  bad[132] = bad[133] = bad[134] = static_cast<char>(0x7f);
  WriteBytes(path, bad);
  EXPECT_CONTAINS(LoadError(path), "not a MATLAB .mat file or corrupt (truncated");
  // Wherever 16 bytes past the descriptive header text are damaged, the loader reports a corrupt file
  // (compressed elements are inflated to their end, so the zlib checksum catches damaged numbers); it
  // never crashes, throws anything else or silently returns altered data.
  int checked = 0;
  for (size_t at = 116; at + 16 <= good.size(); at += 97) {
    bad = good;
    for (size_t i = at; i < at + 16; ++i) bad[i] = static_cast<char>(bad[i] ^ 0x5A);
    WriteBytes(path, bad);
    EXPECT_CONTAINS(LoadError(path), "not a MATLAB .mat file or corrupt");
    ++checked;
  }
  EXPECT_GT(checked, 20);
  // The header text is free-form: damaging it changes nothing.
  bad = good;
  for (size_t i = 0; i < 100; ++i) bad[i] = 'x';
  WriteBytes(path, bad);
  EXPECT_EQ(LoadError(path), "(no InputError)");
}

// A compressed variable is inflated and walked like an uncompressed one before MATIO sees it: a
// sub-element whose tag claims 1.6 GB inside a 130-byte variable is refused, never allocated (the
// fuzz regression input tests/fuzz/regressions/dataset_mat/compressed-subelement-claims-1.6GB.mat).
TEST(DatasetMatLoad, CompressedVariableWhoseElementClaimsTooMuch) {
  const std::string path =
      test::SourceDir() + "/tests/fuzz/regressions/dataset_mat/compressed-subelement-claims-1.6GB.mat";
  const std::string e = LoadError(path);
  EXPECT_CONTAINS(e, "not a MATLAB .mat file or corrupt");
  EXPECT_CONTAINS(e, "variable 'U_train'");
  EXPECT_CONTAINS(e, "claims 1600000000 bytes");
}

TEST(DatasetMatLoad, MissingVariable) {
  const std::string dir = test::TempDir("mat-missing-var");
  const std::string path = dir + "/m.mat";
  RequiredVariables(10, "Y_val").Save(path);
  EXPECT_CONTAINS(LoadError(path), path +
                                       ": variable 'Y_val' is missing (a data set file needs U_train, Y_train, U_val, "
                                       "Y_val, U_test, Y_test)");
  RequiredVariables(10, "U_train").Save(path);
  EXPECT_CONTAINS(LoadError(path), "variable 'U_train' is missing");
  // Half of a pair.
  MatV5Writer w = RequiredVariables(10);
  w.Scalar("U_max", 17.0);
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": variable 'U_max' is present but 'U_min' is missing");
}

TEST(DatasetMatLoad, MismatchedLengthsAndShapes) {
  const std::string dir = test::TempDir("mat-mismatch");
  const std::string path = dir + "/m.mat";
  MatV5Writer w = RequiredVariables(10, "Y_test");
  w.Double("Y_test", Eigen::MatrixXd::Constant(9, 1, 7.0));
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": test experiment 0: U_test has 10 samples but Y_test has 9");

  w = RequiredVariables(10, "U_val");
  w.Double("U_val", Eigen::MatrixXd::Constant(10, 2, 14.0));
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": U_val is 10×2 but Y_val is 10×1");

  w = RequiredVariables(10);
  w.Double("Y_train_clean", Eigen::MatrixXd::Constant(8, 1, 7.0));
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": Y_train_clean is 8×1 but Y_train is 10×1");

  w = RequiredVariables(10);
  w.Double("U_min", Eigen::MatrixXd::Constant(1, 2, 7.0));
  w.Scalar("U_max", 17.0);
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path),
                  path + ": variable 'U_min' must hold one value per channel (1: a scalar; it is 1×2)");

  w = RequiredVariables(10, "U_train");
  w.Double("U_train", Eigen::MatrixXd(0, 0));
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": U_train is 0×0 but Y_train is 10×1");

  w = RequiredVariables(10);
  w.Scalar("U_min", 17.0);
  w.Scalar("U_max", 12.5);
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": input range of 'u': [17, 12.5]");
}

TEST(DatasetMatLoad, WrongTypes) {
  const std::string dir = test::TempDir("mat-types");
  const std::string path = dir + "/t.mat";
  MatV5Writer w = RequiredVariables(10, "U_train");
  w.Int32("U_train", {13, 14, 15, 16, 13, 14, 15, 16, 13, 14});
  w.Save(path);
  EXPECT_CONTAINS(
      LoadError(path),
      path +
          ": variable 'U_train' must be a real double matrix, or a T × E × n array of n channels (it is 10×1 int32)");

  w = RequiredVariables(10, "Y_val");
  w.Complex("Y_val", Eigen::MatrixXd::Constant(10, 1, 7.0));
  w.Save(path);
  EXPECT_CONTAINS(
      LoadError(path),
      "variable 'Y_val' must be a real double matrix, or a T × E × n array of n channels (it is 10×1 complex double)");

  w = RequiredVariables(10, "Y_test");
  w.Double3D("Y_test", 10, 1, 2);
  w.Save(path);
  // A third dimension is the channels: two outputs in the test split where the others have one.
  EXPECT_CONTAINS(LoadError(path), "the test split has 1 input(s) and 2 output(s), the training split 1 and 1");
}

TEST(DatasetMatLoad, NaNAndInfNameFileVariableAndSample) {
  const std::string dir = test::TempDir("mat-nonfinite");
  const std::string path = dir + "/n.mat";
  Eigen::MatrixXd y = Eigen::VectorXd::LinSpaced(10, 6.0, 8.0);
  y(3) = kNaN;
  MatV5Writer w = RequiredVariables(10, "Y_train");
  w.Double("Y_train", y);
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": train experiment 0: Y_train is NaN at sample 3 (output 'y')");

  Eigen::MatrixXd u = Eigen::MatrixXd::Constant(10, 1, 14.0);
  u(7) = -kInf;
  w = RequiredVariables(10, "U_val");
  w.Double("U_val", u);
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path, {10.0, "q3", "pH"}),
                  path + ": validation experiment 0: U_val is -Inf at sample 7 (input 'q3')");

  w = RequiredVariables(10);
  w.Scalar("Y_min", kNaN);
  w.Scalar("Y_max", 9.0);
  w.Save(path);
  EXPECT_CONTAINS(LoadError(path), path + ": output range [nan, 9] from Y_min/Y_max is not a finite interval");
}

// ---- load errors: CSV --------------------------------------------------------------------------------

class DatasetCsvLoad : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::TempDir("csv-errors"); }
  // Writes the comment line, `header` and `rows`, and returns the loader's message.
  std::string Error(const std::string& header, const std::string& rows,
                    const std::string& comment = "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10") {
    path_ = dir_ + "/file.csv";
    WriteBytes(path_, comment + "\n" + header + "\n" + rows);
    return LoadError(path_);
  }
  static std::string GoodRows() {
    return "train,0,0,0,13,6.5\ntrain,0,1,10,16,7.5\nvalidation,0,0,0,14,7\ntest,0,0,0,15,7.2\n";
  }
  std::string dir_, path_;
};

TEST_F(DatasetCsvLoad, GoodFileLoads) {
  EXPECT_EQ(Error("split,experiment,k,t_s,q3,pH", GoodRows()), "(no InputError)");
  // Windows line endings and blank lines are fine too.
  EXPECT_EQ(Error("split,experiment,k,t_s,q3,pH\r",
                  "train,0,0,0,13,6.5\r\ntrain,0,1,10,16,7.5\r\n\r\n"
                  "validation,0,0,0,14,7\r\ntest,0,0,0,15,7.2\r\n"),
            "(no InputError)");
}

TEST_F(DatasetCsvLoad, MissingOrBadCommentLine) {
  path_ = dir_ + "/file.csv";
  WriteBytes(path_, "split,experiment,k,t_s,q3,pH\n" + GoodRows());
  EXPECT_CONTAINS(LoadError(path_),
                  path_ + ":1: expected the first line '# issmpc dataset v1 inputs=<names> outputs=<names>");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", GoodRows(), "# issmpc dataset v2 inputs=q3 outputs=pH"),
                  "file.csv:1: unsupported format version");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", GoodRows(), "# issmpc dataset v1 inputs=q3"),
                  "file.csv:1: the first line must name the outputs");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", GoodRows(), "# issmpc dataset v1 inputs=q3 outputs=pH Ts=10"),
                  "file.csv:1: unknown key 'Ts' (known: inputs, outputs, sample_time_s");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", GoodRows(), "# issmpc dataset v1 inputs=q3 outputs=pH u_min=1"),
                  "file.csv:1: u_min is given but u_max is missing");
  EXPECT_CONTAINS(
      Error("split,experiment,k,t_s,q3,pH", GoodRows(), "# issmpc dataset v1 inputs=q3 outputs=pH u_min=1,2 u_max=3,4"),
      "file.csv:1: u_min has 2 values but there is 1 input");
  EXPECT_CONTAINS(
      Error("split,experiment,k,t_s,q3,pH", GoodRows(), "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=-1"),
      "file.csv:1: sample_time_s=-1 is not a positive number");
  EXPECT_CONTAINS(Error("", "", "# issmpc dataset v1 inputs=q3 outputs=pH"), "file.csv: no header line");
}

TEST_F(DatasetCsvLoad, BadHeader) {
  EXPECT_CONTAINS(Error("experiment,split,k,t_s,q3,pH", GoodRows()),
                  "file.csv:2: the header must start with 'split,experiment,k,t_s' (expected "
                  "'split,experiment,k,t_s,q3,pH[,pH_clean]'");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3", GoodRows()), "file.csv:2: missing column 'pH'");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH,temp", GoodRows()),
                  "file.csv:2: unknown column 'temp' (line 1 names inputs=q3 outputs=pH");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH,q3", GoodRows()), "file.csv:2: column 'q3' appears twice");
  EXPECT_CONTAINS(
      Error("split,experiment,k,t_s,q1,q3,pH,pH_clean", GoodRows(), "# issmpc dataset v1 inputs=q1,q3 outputs=pH,h"),
      "file.csv:2: missing column 'h'");
}

TEST_F(DatasetCsvLoad, WrongFieldCount) {
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,13,6.5\ntrain,0,1,10,16\n"),
                  "file.csv:4: 5 fields but the header (line 2) has 6 columns");
}

TEST_F(DatasetCsvLoad, BadNumber) {
  std::string rows;
  for (int k = 0; k < 14; ++k) rows += "train,0," + std::to_string(k) + ",0,13,6.5\n";
  rows += "train,0,14,0,13,abc\n";  // line 17
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", rows), "file.csv:17: column 'pH': 'abc' is not a number");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,,6.5\n"),
                  "file.csv:3: column 'q3': '' is not a number");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,1.5.2,6.5\n"),
                  "file.csv:3: column 'q3': '1.5.2' is not a number");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,x,0,0,13,6.5\n"),
                  "file.csv:3: column 'experiment': 'x' is not a non-negative integer");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,-1,0,13,6.5\n"),
                  "file.csv:3: column 'k': '-1' is not a non-negative integer");
}

TEST_F(DatasetCsvLoad, NaNAndInf) {
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,13,6.5\ntrain,0,1,0,13,nan\n"),
                  "file.csv:4: column 'pH' is NaN (train experiment 0, k = 1)");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,13,6.5\nvalidation,0,0,0,-inf,7\n"),
                  "file.csv:4: column 'q3' is -Inf (validation experiment 0, k = 0)");
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,1e999,6.5\n"), "column 'q3' is +Inf");
}

TEST_F(DatasetCsvLoad, UnknownSplit) {
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "training,0,0,0,13,6.5\n"),
                  "file.csv:3: unknown split 'training' (allowed: train, validation, test)");
}

TEST_F(DatasetCsvLoad, NonContiguousSamplesAndExperiments) {
  const std::string h = "split,experiment,k,t_s,q3,pH";
  EXPECT_CONTAINS(Error(h, "train,0,0,0,13,6.5\ntrain,0,1,0,13,6.5\ntrain,0,3,0,13,6.5\n"),
                  "file.csv:5: k = 3 after k = 1 in train experiment 0 (k must count 0, 1, 2, ... without gaps)");
  EXPECT_CONTAINS(Error(h, "train,0,1,0,13,6.5\n"), "file.csv:3: train experiment 0 starts at k = 1");
  EXPECT_CONTAINS(Error(h, "train,0,0,0,13,6.5\ntest,0,0,0,13,6.5\ntrain,0,1,0,13,6.5\n"),
                  "file.csv:5: train experiment 0 appears again (the rows of an experiment must be contiguous)");
  EXPECT_CONTAINS(Error(h, "train,0,0,0,13,6.5\ntrain,2,0,0,13,6.5\n"),
                  "file.csv:4: train experiment 2 follows experiment 0");
}

TEST_F(DatasetCsvLoad, CleanColumnsAllOrNothingPerExperiment) {
  const std::string h = "split,experiment,k,t_s,q3,pH,pH_clean";
  EXPECT_CONTAINS(Error(h, "train,0,0,0,13,6.5,6.4\ntrain,0,1,0,13,6.5,\n"),
                  "file.csv:4: the _clean columns are empty but given on line 3 of train experiment 0");
  // Given for one experiment, empty for another: fine.
  EXPECT_EQ(Error(h, "train,0,0,0,13,6.5,6.4\ntrain,0,1,0,16,7.5,7.4\nvalidation,0,0,0,14,7,\ntest,0,0,0,15,7.2,\n"),
            "(no InputError)");
}

TEST_F(DatasetCsvLoad, EmptySplit) {
  EXPECT_CONTAINS(Error("split,experiment,k,t_s,q3,pH", "train,0,0,0,13,6.5\ntrain,0,1,0,16,7.5\ntest,0,0,0,15,7\n"),
                  "file.csv: the validation split is empty");
}

// ---- the authors' data set (docs/paper-notes.md#dataset-6000) ------------------------------------------

TEST(Dataset6000, ImportsTheAuthorsDataSet) {
  ISSMPC_REQUIRE_SHARED_DATA(path, "Dataset_6000.mat");
  DatasetImportOptions o;
  o.input_name = "q3";
  o.output_name = "pH";
  const Dataset d = LoadDataset(path, o);
  ASSERT_EQ(d.train.size(), 1u);
  ASSERT_EQ(d.validation.size(), 1u);
  ASSERT_EQ(d.test.size(), 1u);
  EXPECT_EQ(d.train[0].num_samples(), 6000);
  EXPECT_EQ(d.validation[0].num_samples(), 2500);
  EXPECT_EQ(d.test[0].num_samples(), 2500);
  EXPECT_EQ(d.sample_time_s, 10.0);
  EXPECT_EQ(d.input_names, std::vector<std::string>{"q3"});
  EXPECT_EQ(d.normalization.u_min(0), 12.5);
  EXPECT_EQ(d.normalization.u_max(0), 17.0);
  EXPECT_TRUE(d.normalization.valid());
  // The training output spans about [5.9, 9.2] pH (docs/paper-notes.md#ph-input-range); the other splits lie inside it.
  const SplitSummary train = Summarize(d.train);
  EXPECT_NEAR(train.y_min(0), 5.9, 0.05);
  EXPECT_NEAR(train.y_max(0), 9.2, 0.05);
  for (Split s : {Split::kValidation, Split::kTest}) {
    const SplitSummary sum = Summarize(d.split(s));
    SCOPED_TRACE(ToString(s));
    EXPECT_GT(sum.y_min(0), 5.8);
    EXPECT_LT(sum.y_max(0), 9.3);
    EXPECT_GT(sum.y_max(0) - sum.y_min(0), 2.5);
  }
  // The recorded input: levels in [12.5, 17] plus small noise.
  for (Split s : {Split::kTrain, Split::kValidation, Split::kTest}) {
    const SplitSummary sum = Summarize(d.split(s));
    EXPECT_GT(sum.u_min(0), 12.3);
    EXPECT_LT(sum.u_max(0), 17.2);
  }
  // y normalisation fitted on the training output.
  EXPECT_EQ(d.normalization.y_min(0), d.train[0].y.minCoeff());
  EXPECT_EQ(d.normalization.y_max(0), d.train[0].y.maxCoeff());
  // And it survives a trip through both formats unchanged.
  const std::string dir = test::TempDir("dataset6000");
  SaveDataset(d, dir + "/d.csv");
  ExpectSameDataset(d, LoadDataset(dir + "/d.csv"));
  SaveDataset(d, dir + "/d.mat");
  ExpectSameDataset(d, LoadDataset(dir + "/d.mat", o));
}

}  // namespace
}  // namespace issmpc
