// Tests of the model file (framework/src/lstm_io.cpp, format in lstm_io.h): an exact round trip, the
// stored certificate, and every refusal with a message that names the file and the field.
#include "issmpc/lstm_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/rng.h"
#include "test_util.h"

namespace issmpc {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

LstmModelFile SampleFile() {
  LstmModelFile f;
  f.model = LstmModel::Random(3, 2, 2, 2718, 0.9);
  Rng rng(2718, 3);
  for (int i = 0; i < 2; ++i) f.model.b_y[i] = rng.Uniform(-1, 1);
  // Values that need all 17 significant digits, and extremes, to catch lossy number formatting.
  f.model.W(0, 0) = 0.1 + 0.2;
  f.model.U(1, 2) = 1.0 / 3.0;
  f.model.b[5] = -2.5e-300;
  f.model.C(1, 0) = 123456789.123456789;
  f.normalization.u_min =
      (Eigen::VectorXd(2) << 12.5, -1.0).finished();  // q3 range, docs/paper-notes.md#ph-input-range
  f.normalization.u_max = (Eigen::VectorXd(2) << 17.0, 1.0).finished();
  f.normalization.y_min = (Eigen::VectorXd(2) << 5.9, 0.0).finished();
  f.normalization.y_max = (Eigen::VectorXd(2) << 9.2, 1.0 / 7.0).finished();
  f.sample_time_s = 7.5;
  f.input_names = {"q3", "q2"};
  f.output_names = {"pH", "h"};
  f.metadata = {{"trainer", "ceres"}, {"note", "a \"quoted\" ∂ string\nwith a newline"}, {"epochs", "120"}};
  return f;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(LstmModelFile, SaveLoadRoundTripIsExact) {
  const std::string dir = test::TempDir("lstm-io-roundtrip");
  const std::string path = dir + "/model.json";
  const LstmModelFile f = SampleFile();
  SaveModelFile(f, path);
  const LstmModelFile g = LoadModelFile(path);
  EXPECT_EQ(g.model.nx(), 3);
  EXPECT_EQ(g.model.nu(), 2);
  EXPECT_EQ(g.model.ny(), 2);
  // Bit-exact weights.
  EXPECT_EQ(g.model.W, f.model.W);
  EXPECT_EQ(g.model.U, f.model.U);
  EXPECT_EQ(g.model.b, f.model.b);
  EXPECT_EQ(g.model.C, f.model.C);
  EXPECT_EQ(g.model.b_y, f.model.b_y);
  EXPECT_EQ(g.model.params(), f.model.params());
  EXPECT_EQ(g.normalization.u_min, f.normalization.u_min);
  EXPECT_EQ(g.normalization.u_max, f.normalization.u_max);
  EXPECT_EQ(g.normalization.y_min, f.normalization.y_min);
  EXPECT_EQ(g.normalization.y_max, f.normalization.y_max);
  EXPECT_EQ(g.sample_time_s, 7.5);
  EXPECT_EQ(g.input_names, f.input_names);
  EXPECT_EQ(g.output_names, f.output_names);
  EXPECT_EQ(g.metadata, f.metadata);
  // Saving what was loaded gives the same bytes.
  SaveModelFile(g, dir + "/model2.json");
  EXPECT_EQ(ReadText(dir + "/model2.json"), ReadText(path));
  // Gate blocks are stored under the paper's names: W_f is rows [0, n_x) of W (LstmGate order f, i, o, c).
  const json j = json::parse(ReadText(path));
  EXPECT_EQ(j.at("format"), "issmpc-lstm");
  EXPECT_EQ(j.at("version"), 1);
  EXPECT_EQ(j.at("weights").at("W_o").at(1).at(0).get<double>(), f.model.Wg(kGateO)(1, 0));
  EXPECT_EQ(j.at("weights").at("U_c").at(2).at(1).get<double>(), f.model.Ug(kGateC)(2, 1));
  EXPECT_EQ(j.at("weights").at("b_i").at(0).get<double>(), f.model.bg(kGateI)[0]);
  EXPECT_EQ(j.at("weights").at("C").size(), 2u);     // n_y rows
  EXPECT_EQ(j.at("weights").at("C")[0].size(), 3u);  // of n_x
  fs::remove_all(dir);
}

TEST(LstmModelFile, StoredCertificateMatchesCertify) {
  const std::string dir = test::TempDir("lstm-io-cert");
  const std::string path = dir + "/model.json";
  LstmModelFile f = SampleFile();
  SaveModelFile(f, path);
  const json stored = json::parse(ReadText(path)).at("certificate");
  const LstmCertificate c = Certify(f.model, 1.0);
  EXPECT_EQ(stored, json::parse(CertificateJson(c)));
  EXPECT_EQ(stored.at("u_max").get<double>(), 1.0);
  EXPECT_EQ(stored.at("r1").get<double>(), c.r1);
  EXPECT_EQ(stored.at("r2").get<double>(), c.r2);
  EXPECT_EQ(stored.at("delta_iss").get<bool>(), c.delta_iss);
  EXPECT_EQ(stored.at("iss").get<bool>(), c.iss);
  EXPECT_EQ(stored.at("sigma_g_f").get<double>(), c.bounds.sigma_g_f);
  EXPECT_EQ(stored.at("norm_U_c").get<double>(), c.bounds.norm_U_c);
  EXPECT_EQ(stored.at("x_bound").get<double>(), c.x_bound);
  EXPECT_EQ(stored.at("rho_a_delta").get<double>(), c.rho_A_delta);
  for (int r = 0; r < 2; ++r)
    for (int k = 0; k < 2; ++k) {
      EXPECT_EQ(stored.at("A_delta").at(r).at(k).get<double>(), c.A_delta(r, k));
      EXPECT_EQ(stored.at("A").at(r).at(k).get<double>(), c.A(r, k));
    }
  // The certificate in the file is recomputed from the weights, not carried over: a tampered
  // certificate is ignored on load and replaced on the next save.
  json j = json::parse(ReadText(path));
  j["certificate"]["r1"] = -123.0;
  j["certificate"]["delta_iss"] = true;
  WriteText(path, j.dump(2));
  const LstmModelFile g = LoadModelFile(path);
  SaveModelFile(g, path);
  EXPECT_EQ(json::parse(ReadText(path)).at("certificate").at("r1").get<double>(), c.r1);
  fs::remove_all(dir);
}

TEST(LstmModelFile, OptionalFieldsFallBackToDefaults) {
  const std::string dir = test::TempDir("lstm-io-defaults");
  const std::string path = dir + "/model.json";
  SaveModelFile(SampleFile(), path);
  json j = json::parse(ReadText(path));
  j.erase("input_names");
  j.erase("output_names");
  j.erase("metadata");
  j.erase("certificate");
  j.erase("sample_time_s");
  WriteText(path, j.dump());
  const LstmModelFile g = LoadModelFile(path);
  EXPECT_EQ(g.input_names, (std::vector<std::string>{"u0", "u1"}));
  EXPECT_EQ(g.output_names, (std::vector<std::string>{"y0", "y1"}));
  EXPECT_TRUE(g.metadata.empty());
  EXPECT_EQ(g.sample_time_s, 10.0);
  // Not recorded: a run cannot check them against its plant, and a re-save does not invent them.
  EXPECT_FALSE(g.records_sample_time);
  EXPECT_FALSE(g.records_names);
  SaveModelFile(g, path);
  const json k = json::parse(ReadText(path));
  EXPECT_FALSE(k.contains("sample_time_s"));
  EXPECT_FALSE(k.contains("input_names"));
  EXPECT_FALSE(k.contains("output_names"));
  fs::remove_all(dir);
}

TEST(LstmModelFile, RecordsThePlantItWasIdentifiedOn) {
  const std::string dir = test::TempDir("lstm-io-plant");
  const std::string path = dir + "/model.json";
  SaveModelFile(SampleFile(), path);
  const LstmModelFile g = LoadModelFile(path);
  EXPECT_TRUE(g.records_sample_time);
  EXPECT_TRUE(g.records_names);
  // Names of the wrong count are not recorded (u0, u1 instead).
  json j = json::parse(ReadText(path));
  j["input_names"] = {"q3"};
  WriteText(path, j.dump());
  const LstmModelFile h = LoadModelFile(path);
  EXPECT_FALSE(h.records_names);
  EXPECT_EQ(h.input_names, (std::vector<std::string>{"u0", "u1"}));
  EXPECT_TRUE(h.records_sample_time);
  fs::remove_all(dir);
}

// ---- Refusals ----------------------------------------------------------------------------------------

class LstmModelFileRefusal : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::TempDir("lstm-io-refusal");
    path_ = dir_ + "/bad_model.json";
    SaveModelFile(SampleFile(), dir_ + "/good.json");
    good_ = json::parse(ReadText(dir_ + "/good.json"));
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Loads `text` from a file and expects an InputError whose message names the file and contains
  // every fragment.
  void ExpectRefusedText(const std::string& text, const std::vector<std::string>& fragments) {
    WriteText(path_, text);
    try {
      LoadModelFile(path_);
      ADD_FAILURE() << "accepted a file that should be refused with: " << (fragments.empty() ? "" : fragments[0]);
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path_), std::string::npos) << "message does not name the file: " << msg;
      for (const auto& frag : fragments)
        EXPECT_NE(msg.find(frag), std::string::npos) << "no '" << frag << "' in: " << msg;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "refused, but not with an InputError (the CLI reports those as input problems): " << e.what();
    }
  }
  void ExpectRefused(const json& j, const std::vector<std::string>& fragments) {
    ExpectRefusedText(j.dump(2), fragments);
  }

  std::string dir_, path_;
  json good_;
};

TEST_F(LstmModelFileRefusal, TheUnmodifiedFileIsAccepted) {
  WriteText(path_, good_.dump());
  EXPECT_NO_THROW(LoadModelFile(path_));
}

TEST_F(LstmModelFileRefusal, MissingFile) {
  try {
    LoadModelFile(dir_ + "/absent.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir_ + "/absent.json"), std::string::npos) << e.what();
  }
}

TEST_F(LstmModelFileRefusal, MalformedJson) {
  ExpectRefusedText("{ \"format\": \"issmpc-lstm\", ", {"not a valid JSON"});
  ExpectRefusedText("[1, 2, 3]", {"JSON object"});
  // A NaN literal is not JSON: refused as malformed, naming the file.
  std::string text = good_.dump(2);
  const std::string key = "\"b_c\": [\n";
  const auto pos = text.find(key);
  ASSERT_NE(pos, std::string::npos);
  const auto num_end = text.find_first_of(",\n]", pos + key.size() + 1);
  text.replace(pos + key.size(), num_end - pos - key.size(), "      NaN");
  ExpectRefusedText(text, {"not a valid JSON"});
}

TEST_F(LstmModelFileRefusal, WrongFormatOrVersion) {
  json j = good_;
  j["format"] = "keras-h5";
  ExpectRefused(j, {"'format'", "issmpc-lstm"});
  j = good_;
  j.erase("format");
  ExpectRefused(j, {"'format'", "missing"});
  j = good_;
  j["version"] = 2;
  ExpectRefused(j, {"'version'", "must be 1"});
  j = good_;
  j["version"] = "1";
  ExpectRefused(j, {"'version'"});
}

TEST_F(LstmModelFileRefusal, MissingWeight) {
  json j = good_;
  j["weights"].erase("U_o");
  ExpectRefused(j, {"'weights.U_o'", "missing"});
  j = good_;
  j["weights"].erase("b_y");
  ExpectRefused(j, {"'weights.b_y'", "missing"});
  j = good_;
  j.erase("weights");
  ExpectRefused(j, {"'weights'", "missing"});
}

TEST_F(LstmModelFileRefusal, WrongShapeOfAWeight) {
  // W_f is n_x × n_u = 3 × 2.
  json j = good_;
  j["weights"]["W_f"].push_back(json::array({0.1, 0.2}));
  ExpectRefused(j, {"'weights.W_f'", "3 rows", "3 × 2", "got 4 rows"});
  j = good_;
  j["weights"]["W_f"].erase(0);
  ExpectRefused(j, {"'weights.W_f'", "got 2 rows"});
  j = good_;
  j["weights"]["W_f"][1].push_back(0.3);
  ExpectRefused(j, {"'weights.W_f[1]'", "2 numbers", "3 × 2"});
  j = good_;
  j["weights"]["W_f"] = 0.5;
  ExpectRefused(j, {"'weights.W_f'", "3 × 2"});
  j = good_;
  j["weights"]["C"][0] = json::array({1.0});  // C is n_y × n_x = 2 × 3
  ExpectRefused(j, {"'weights.C[0]'", "3 numbers"});
  j = good_;
  j["weights"]["b_o"].push_back(1.0);
  ExpectRefused(j, {"'weights.b_o'", "3 numbers", "got 4"});
  j = good_;
  j["nx"] = 4;  // every matrix now has the wrong shape; the first one read is named
  ExpectRefused(j, {"'weights.W_f'", "4 rows"});
}

TEST_F(LstmModelFileRefusal, NonFiniteOrNonNumericWeight) {
  json j = good_;
  j["weights"]["U_c"][1][2] = nullptr;  // what a NaN becomes in most JSON writers
  ExpectRefused(j, {"'weights.U_c[1][2]'", "not finite"});
  j = good_;
  j["weights"]["b_f"][0] = nullptr;
  ExpectRefused(j, {"'weights.b_f[0]'", "not finite"});
  j = good_;
  j["weights"]["b_i"][2] = "0.5";
  ExpectRefused(j, {"'weights.b_i[2]'", "must be a number"});
  j = good_;
  j["weights"]["W_c"][0][1] = true;
  ExpectRefused(j, {"'weights.W_c[0][1]'", "must be a number"});
  j = good_;
  j["normalization"]["y_max"][0] = "high";
  ExpectRefused(j, {"'normalization.y_max[0]'", "must be a number"});
}

TEST_F(LstmModelFileRefusal, OverflowingNumberLiteralIsAnInputError) {
  // An overflowing literal is valid JSON syntax but no double: it must be refused like any other bad
  // input (InputError naming the file), never loaded as ±inf nor escape as a JSON library exception.
  std::string text = good_.dump(2);
  const std::string key = "\"b_y\": [\n";
  const auto pos = text.find(key);
  ASSERT_NE(pos, std::string::npos);
  const auto num_end = text.find_first_of(",\n]", pos + key.size() + 1);
  text.replace(pos + key.size(), num_end - pos - key.size(), "      1e999");
  ExpectRefusedText(text, {});
}

TEST_F(LstmModelFileRefusal, InvalidNormalization) {
  json j = good_;
  j["normalization"]["y_max"][0] = j["normalization"]["y_min"][0];  // max = min
  ExpectRefused(j, {"'normalization'", "max > min"});
  j = good_;
  j["normalization"]["u_max"][1] = -5.0;  // max < min
  ExpectRefused(j, {"'normalization'", "max > min"});
  j = good_;
  j["normalization"]["u_min"] = json::array({12.5});  // n_u = 2 entries needed
  ExpectRefused(j, {"'normalization.u_min'", "2 numbers"});
  j = good_;
  j["normalization"].erase("y_min");
  ExpectRefused(j, {"'normalization.y_min'", "missing"});
}

TEST_F(LstmModelFileRefusal, InvalidDimensions) {
  json j = good_;
  j["nx"] = 0;
  ExpectRefused(j, {"'nx'", ">= 1"});
  j = good_;
  j["nu"] = -1;
  ExpectRefused(j, {"'nu'", ">= 1"});
  j = good_;
  j["ny"] = 1.5;
  ExpectRefused(j, {"'ny'", "integer"});
  j = good_;
  j.erase("nx");
  ExpectRefused(j, {"'nx'", "missing"});
}

TEST_F(LstmModelFileRefusal, DimensionBeyondIntRangeIsRefused) {
  // 2³² + 3 narrows to 3 in a 32-bit int: the file must not load as an n_x = 3 network.
  json j = good_;
  j["nx"] = 4294967299LL;
  ExpectRefused(j, {"'nx'"});
  j = good_;
  j["nx"] = -4294967293LL;  // also narrows to 3
  ExpectRefused(j, {"'nx'"});
  j = good_;
  j["nu"] = 10001;  // above the documented sanity limit
  ExpectRefused(j, {"'nu'"});
}

TEST_F(LstmModelFileRefusal, InvalidSampleTime) {
  json j = good_;
  j["sample_time_s"] = 0.0;
  ExpectRefused(j, {"'sample_time_s'", "> 0"});
  j = good_;
  j["sample_time_s"] = "10";
  ExpectRefused(j, {"'sample_time_s'", "number"});
}

TEST(LstmModelFileSave, RefusesNonFiniteWeightsAndLeavesNoFile) {
  const std::string dir = test::TempDir("lstm-io-save-nan");
  const std::string path = dir + "/model.json";
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    LstmModelFile f = SampleFile();
    f.model.U(2, 1) = bad;
    try {
      SaveModelFile(f, path);
      ADD_FAILURE() << "saved a model with weight " << bad;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("non-finite"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(path));
    EXPECT_TRUE(fs::is_empty(dir)) << "a temporary file was left behind";
  }
  // An existing file is left untouched by a refused save.
  SaveModelFile(SampleFile(), path);
  const std::string before = ReadText(path);
  LstmModelFile f = SampleFile();
  f.model.b_y[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_ANY_THROW(SaveModelFile(f, path));
  EXPECT_EQ(ReadText(path), before);
  fs::remove_all(dir);
}

// The writer must not produce a file its own reader refuses: a normalisation whose sizes do not match
// n_u / n_y (here: left empty) or that is invalid must be refused at save time, leaving no file.
TEST(LstmModelFileSave, RefusesAFileThatLoadWouldRefuse) {
  const std::string dir = test::TempDir("lstm-io-save-invalid");
  const std::string path = dir + "/model.json";
  LstmModelFile f = SampleFile();
  f.normalization = Normalization();  // empty: LoadModelFile refuses 'normalization.u_min'
  bool refused = false;
  try {
    SaveModelFile(f, path);
  } catch (const std::exception& e) {
    refused = true;
    EXPECT_NE(std::string(e.what()).find("normalization"), std::string::npos) << e.what();
  }
  if (!refused) {
    ADD_FAILURE() << "SaveModelFile wrote a model file without a normalisation";
    EXPECT_THROW(LoadModelFile(path), InputError);  // what a reader of that file then gets
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace issmpc
