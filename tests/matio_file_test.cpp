// The MATIO wrapper (framework/src/data/matio_file.h): what it writes reads back exactly, in order; it
// runs the structural check before MATIO sees a file; and it serialises every use of MATIO, which
// keeps global state (matio_file.h), across threads.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/rng.h"
#include "matio_file.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {
namespace fs = std::filesystem;

// Values with full mantissas, signed zeros and extremes: a lossy path would show.
Eigen::MatrixXd Awkward(int rows, int cols, std::uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = rng.Normal(0.0, 1e3);
  if (m.size() > 3) {
    m(0) = -0.0;
    m(1) = std::numeric_limits<double>::denorm_min();
    m(2) = std::numeric_limits<double>::max();
  }
  return m;
}

bool SameBits(const std::vector<double>& a, const Eigen::MatrixXd& b) {
  return a.size() == static_cast<size_t>(b.size()) && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

std::string ReaderError(const std::string& path) {
  try {
    MatioReader file(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(MatioFile, WritesAndReadsBackExactlyInFileOrder) {
  const std::string path = test::TempDir("matio-roundtrip") + "/v.mat";
  const Eigen::MatrixXd b = Awkward(4, 3, 1), a = Eigen::MatrixXd::Constant(1, 1, 2.5);
  WriteMatV5(path, {{"b", b}, {"a", a}, {"empty", Eigen::MatrixXd(0, 0)}});
  MatioReader file(path);
  EXPECT_EQ(file.path(), path);
  EXPECT_EQ(file.names(), (std::vector<std::string>{"b", "a", "empty"}));  // as written, not sorted
  EXPECT_TRUE(file.Has("a"));
  EXPECT_FALSE(file.Has("c"));
  const MatVariable vb = file.Read("b");
  EXPECT_EQ(vb.Describe(), "4×3 double");
  EXPECT_TRUE(vb.is_double);
  EXPECT_FALSE(vb.is_complex);
  EXPECT_TRUE(SameBits(vb.values, b));  // column-major, bit for bit (the sign of -0 included)
  EXPECT_TRUE(SameBits(file.Read("a").values, a));
  const MatVariable empty = file.Read("empty");
  EXPECT_EQ(empty.dims, (std::vector<size_t>{0, 0}));
  EXPECT_TRUE(empty.values.empty());
}

TEST(MatioFile, DescribesVariablesAsMessagesNameThem) {
  MatVariable v;
  v.class_name = "int32";
  v.dims = {10, 1};
  EXPECT_EQ(v.Describe(), "10×1 int32");
  v.class_name = "double";
  v.is_complex = true;
  v.dims = {10, 1, 2};
  EXPECT_EQ(v.Describe(), "10×1×2 complex double");
  v.is_complex = false;
  v.is_logical = true;
  v.dims.clear();
  EXPECT_EQ(v.Describe(), "logical double");
}

TEST(MatioFile, CountsElementsAndRefusesImpossibleDimensions) {
  MatVariable v;
  std::size_t n = 7;
  v.dims = {6000, 3};
  ASSERT_TRUE(v.ElementCount(&n));
  EXPECT_EQ(n, 18000u);
  v.dims = {0, std::numeric_limits<std::size_t>::max()};  // empty, however large the other side
  ASSERT_TRUE(v.ElementCount(&n));
  EXPECT_EQ(n, 0u);
  // 2^31 × 2^30 doubles are 2^64 bytes: one more than an address holds.
  v.dims = {std::size_t{1} << 31, std::size_t{1} << 30};
  EXPECT_FALSE(v.ElementCount(&n));
  v.dims = {std::size_t{1} << 30, std::size_t{1} << 30};  // 2^63 bytes: fits
  ASSERT_TRUE(v.ElementCount(&n));
  EXPECT_EQ(n, std::size_t{1} << 60);
}

TEST(MatioFile, TheStructuralCheckComesFirst) {
  const std::string dir = test::TempDir("matio-check");
  EXPECT_EQ(ReaderError(dir + "/nope.mat"), "cannot read " + dir + "/nope.mat: no such file");
  const std::string path = dir + "/cut.mat";
  WriteMatV5(path, {{"x", Awkward(50, 2, 2)}});
  const auto size = fs::file_size(path);
  fs::resize_file(path, size - 10);
  const std::string e = ReaderError(path);
  EXPECT_EQ(e.rfind(path + ": not a MATLAB .mat file or corrupt (truncated: variable 1 at byte 128 needs ", 0), 0u)
      << e;
}

TEST(MatioFile, AVariableMatioCannotReadIsCorrupt) {
  const std::string path = test::TempDir("matio-unread") + "/v.mat";
  WriteMatV5(path, {{"x", Awkward(3, 1, 3)}});
  MatioReader file(path);
  try {
    file.Read("y");
    ADD_FAILURE() << "reading a variable that is not there succeeded";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": not a MATLAB .mat file or corrupt (variable 'y' cannot be read", 0),
              0u)
        << e.what();
  }
}

TEST(MatioFile, AFailedWriteLeavesNothingBehind) {
  const std::string dir = test::TempDir("matio-write-fail");
  const std::string path = dir + "/missing-folder/v.mat";
  try {
    WriteMatV5(path, {{"x", Awkward(3, 1, 4)}});
    ADD_FAILURE() << "writing into a missing folder succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("cannot write " + path + ": cannot create ", 0), 0u) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(dir));
}

// While one reader is open, a second reader and a writer wait for it: MATIO is used by one thread at a
// time. Without the lock both would finish while the first reader is still open.
TEST(MatioFile, AnOpenReaderHoldsOtherReadersAndWritersBack) {
  const std::string dir = test::TempDir("matio-lock");
  WriteMatV5(dir + "/a.mat", {{"x", Awkward(5, 1, 5)}});
  std::atomic<bool> reader_done{false}, writer_done{false};
  std::thread reader, writer;
  {
    MatioReader first(dir + "/a.mat");
    reader = std::thread([&] {
      MatioReader second(dir + "/a.mat");
      reader_done = true;
    });
    writer = std::thread([&] {
      WriteMatV5(dir + "/b.mat", {{"y", Awkward(5, 1, 6)}});
      writer_done = true;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_FALSE(reader_done) << "a second reader opened while the first was open";
    EXPECT_FALSE(writer_done) << "a writer wrote while a reader was open";
  }
  reader.join();
  writer.join();
  EXPECT_TRUE(reader_done);
  EXPECT_TRUE(writer_done);
}

// Several threads write, read back and refuse .mat files at once: every value comes back exactly and
// every refusal says what it must (a message of one thread never ends up in another's).
TEST(MatioFile, ThreadsReadAndWriteFilesAtOnce) {
  const std::string dir = test::TempDir("matio-threads");
  const Eigen::MatrixXd shared = Awkward(200, 2, 7);
  WriteMatV5(dir + "/shared.mat", {{"s", shared}});
  std::ofstream(dir + "/bad.mat") << std::string(200, '#');  // text: no byte-order mark at bytes 126-127
  constexpr int kThreads = 6, kRounds = 12;
  std::vector<int> failures(kThreads, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int r = 0; r < kRounds; ++r) {
        const std::string path = dir + "/t" + std::to_string(t) + ".mat";
        const Eigen::MatrixXd mine = Awkward(100 + r, 1 + t % 3, 100 * t + r);
        WriteMatV5(path, {{"m", mine}, {"r", Eigen::MatrixXd::Constant(1, 1, r)}});
        {
          MatioReader file(path);  // closed before the next open: a thread holds one reader at a time
          failures[t] += !SameBits(file.Read("m").values, mine);
          failures[t] += file.Read("r").values != std::vector<double>{static_cast<double>(r)};
        }
        failures[t] += !SameBits(MatioReader(dir + "/shared.mat").Read("s").values, shared);
        failures[t] += ReaderError(dir + "/bad.mat") != dir +
                                                            "/bad.mat: not a MATLAB .mat file or corrupt (no MAT "
                                                            "v5/v7.3 header)";
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(failures[t], 0) << "thread " << t;
}

}  // namespace
}  // namespace issmpc::internal
