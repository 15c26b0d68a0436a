// The model seam (issmpc/model.h) and model files of any class (issmpc/model_file.h): the lstm model
// plugin is the paper's LSTM bit for bit, old issmpc-lstm files load through it, a GRU file round-trips,
// bad class fields are located errors, and the authors' published GRU, imported by
// scripts/import-ssnet-gru, is certified with the figures of docs/models.md.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/lstm_io.h"
#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/model_weights.h"
#include "issmpc/rng.h"
#include "test_util.h"

namespace issmpc {
namespace {

const std::string kPaperModel = "/scenarios/models/ph_lstm_nx7.json";

Eigen::MatrixXd RandomInputs(int rows, int cols, std::uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd u(rows, cols);
  for (int k = 0; k < rows; ++k)
    for (int j = 0; j < cols; ++j) u(k, j) = rng.Uniform(-1.0, 1.0);
  return u;
}

bool BitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}

TEST(ModelSeam, OldLstmFileLoadsAsClassLstmAndIsThePapersModelBitForBit) {
  const std::string path = test::SourceDir() + kPaperModel;
  const ModelFile any = LoadAnyModelFile(path, test::BuildRegistry());
  const LstmModelFile lstm = LoadModelFile(path);
  ASSERT_EQ(any.model_class, "lstm");
  EXPECT_EQ(any.model->state_dim(), 2 * lstm.model.nx());
  EXPECT_EQ(any.model->num_params(), lstm.model.num_params());
  // Free run through the seam and through LstmModel: the same bits (the seam adds no arithmetic).
  const Eigen::MatrixXd u = RandomInputs(200, 1, 3);
  const int n = lstm.model.nx();
  const Eigen::VectorXd chi0 = Eigen::VectorXd::Constant(2 * n, 0.1);
  EXPECT_TRUE(BitEqual(any.model->Simulate(u, chi0), lstm.model.Simulate(u, chi0.head(n), chi0.tail(n))));
  // The certificate's residuals are Props. 1–2's r1, r2 (docs/paper-notes.md#test-vector: this model is certified).
  const ModelCertificate c = any.model->Certify(1.0);
  const LstmCertificate lc = Certify(lstm.model, 1.0);
  ASSERT_EQ(c.residuals.size(), 2);
  EXPECT_EQ(c.residuals[0], lc.r1);
  EXPECT_EQ(c.residuals[1], lc.r2);
  EXPECT_TRUE(c.delta_iss);
  EXPECT_EQ(any.normalization.u_min[0], lstm.normalization.u_min[0]);
  EXPECT_EQ(any.sample_time_s, lstm.sample_time_s);
}

TEST(ModelSeam, GruFileRoundTripsAndNamesItsClass) {
  auto gru = test::BuildRegistry().CreateWithDefaults<RecurrentModel>("gru");
  ModelShape shape;
  shape.layers = {5};
  gru->Initialize(shape, 11);
  ModelFile f;
  f.model_class = "gru";
  f.model = std::move(gru);
  f.normalization.u_min = Eigen::VectorXd::Constant(1, 12.5);
  f.normalization.u_max = Eigen::VectorXd::Constant(1, 17.0);
  f.normalization.y_min = Eigen::VectorXd::Constant(1, 5.0);
  f.normalization.y_max = Eigen::VectorXd::Constant(1, 9.0);
  f.input_names = {"q3"};
  f.output_names = {"pH"};
  const std::string dir = test::TempDir("model-seam");
  SaveAnyModelFile(f, dir + "/gru.json");
  const ModelFile back = LoadAnyModelFile(dir + "/gru.json", test::BuildRegistry());
  EXPECT_EQ(back.model_class, "gru");
  EXPECT_TRUE(back.model->shape() == f.model->shape());
  Eigen::VectorXd a(f.model->num_params()), b(back.model->num_params());
  f.model->GetParams(a);
  back.model->GetParams(b);
  EXPECT_TRUE(BitEqual(a, b));
  EXPECT_EQ(back.input_names, f.input_names);
  // The LSTM-only reader says what the file is instead of failing on a missing field.
  try {
    LoadModelFile(dir + "/gru.json");
    ADD_FAILURE() << "LoadModelFile accepted a GRU file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'class' is 'gru'"), std::string::npos) << e.what();
  }
}

TEST(ModelSeam, LstmInTheGenericFormatIsCertifiedByTheCli) {
  const ModelFile paper = LoadAnyModelFile(test::SourceDir() + kPaperModel, test::BuildRegistry());
  ASSERT_EQ(paper.format, "issmpc-lstm");
  ModelFile f;
  f.model_class = "lstm";
  f.model = paper.model->Clone();
  f.normalization = paper.normalization;
  f.input_names = paper.input_names;
  f.output_names = paper.output_names;
  const std::string dir = test::TempDir("model-seam-cli");
  SaveAnyModelFile(f, dir + "/lstm.json");
  const std::string cmd = test::CliPath() + " certify " + dir + "/lstm.json > " + dir + "/out.txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadFile(dir + "/out.txt");
  const std::string out = ReadFile(dir + "/out.txt");
  EXPECT_NE(out.find("class lstm"), std::string::npos) << out;
  EXPECT_NE(out.find("dISS: certified"), std::string::npos) << out;
}

TEST(ModelSeam, SequenceEvaluatorChecksItsArguments) {
  const ModelFile f = LoadAnyModelFile(test::SourceDir() + kPaperModel, test::BuildRegistry());
  auto eval = f.model->MakeSequenceEvaluator();
  const Eigen::MatrixXd u = RandomInputs(20, 1, 5), y = RandomInputs(20, 1, 6);
  const Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(f.model->state_dim());
  Eigen::VectorXd short_gradient(3);
  EXPECT_THROW(eval->Mse(u, y, 5, Eigen::VectorXd::Zero(3), nullptr), std::invalid_argument);
  EXPECT_THROW(eval->Mse(u, y.topRows(10), 5, chi0, nullptr), std::invalid_argument);
  EXPECT_THROW(eval->Mse(u, y, 20, chi0, nullptr), std::invalid_argument);
  EXPECT_THROW(eval->Mse(u, y, 5, chi0, &short_gradient), std::invalid_argument);
  EXPECT_THROW(eval->Residuals(u, y, 5, chi0, nullptr, nullptr), std::invalid_argument);
  EXPECT_NO_THROW(eval->Mse(u, y, 5, chi0, nullptr));
}

// Random initial states (the mismatch stage's scenarios): the LSTM keeps the paper's draw, x_j in
// ±x̄ (the certificate's cell-state bound) and ξ_j in (−1, 1), interleaved; the GRU draws uniformly in
// its invariant unit box (docs/models.md); misuse is std::invalid_argument.
TEST(ModelSeam, InitialStatesAreDrawnFromTheInvariantSet) {
  const ModelFile f = LoadAnyModelFile(test::SourceDir() + kPaperModel, test::BuildRegistry());
  const int n = f.model->state_dim() / 2;
  const double xb = Certify(LoadModelFile(test::SourceDir() + kPaperModel).model, 1.0).x_bound;
  Rng a(7, 3), b(7, 3);
  Eigen::VectorXd chi(2 * n);
  f.model->SampleInitialState(1.0, &a, chi);
  for (int j = 0; j < n; ++j) {
    EXPECT_EQ(chi[j], b.Uniform(-xb, xb)) << j;
    EXPECT_EQ(chi[n + j], b.Uniform(-1.0, 1.0)) << j;
  }
  auto gru = test::BuildRegistry().CreateWithDefaults<RecurrentModel>("gru");
  gru->Initialize(ModelShape{1, 1, {8}}, 4);
  Eigen::VectorXd x(8);
  double largest = 0;
  for (int trial = 0; trial < 50; ++trial) {
    gru->SampleInitialState(1.0, &a, x);
    EXPECT_LE(x.cwiseAbs().maxCoeff(), 1.0);
    largest = std::max(largest, x.cwiseAbs().maxCoeff());
  }
  EXPECT_GT(largest, 0.9);  // 400 uniform draws on (−1, 1) all within ±0.9: probability 0.9^400 ≈ 5e-19
  EXPECT_THROW(gru->SampleInitialState(1.0, nullptr, x), std::invalid_argument);
  EXPECT_THROW(gru->SampleInitialState(0.0, &a, x), std::invalid_argument);
  Eigen::VectorXd wrong(3);
  EXPECT_THROW(gru->SampleInitialState(1.0, &a, wrong), std::invalid_argument);
}

// issmpc/model_weights.h: what an out-of-tree class reads its weights with; every error names the
// source and the field, and the writer's text reads back bit for bit.
TEST(ModelSeam, WeightsReaderLocatesEveryError) {
  WeightsWriter w;
  Eigen::MatrixXd a(2, 3);
  a << 0.1, -2.5e-300, 3.0, 1.0 / 3.0, 0.0, -7.0;
  w.Matrix("A", a);
  w.Vector("b", Eigen::Vector2d(0.25, -1e17));
  const WeightsReader r(w.Json(), "m.json");
  EXPECT_TRUE(BitEqual(r.Matrix("A", 2, 3), a));
  EXPECT_EQ(r.Vector("b", 2)[1], -1e17);
  auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_NE(message([&] { r.Matrix("C", 1, 2); }).find("m.json: model file field 'weights.C' is missing"),
            std::string::npos);
  EXPECT_NE(message([&] { r.Matrix("A", 3, 3); }).find("'weights.A' must be a list of 3 rows"), std::string::npos);
  EXPECT_NE(message([&] { r.Vector("b", 3); }).find("'weights.b' must be a list of 3 numbers, got 2"),
            std::string::npos);
  const WeightsReader nan(R"({"A": [[1, null]]})", "n.json");
  EXPECT_NE(message([&] { nan.Matrix("A", 1, 2); }).find("'weights.A[0][1]' is not finite"), std::string::npos);
  EXPECT_NE(message([] {
              WeightsReader("[1, 2]", "x.json");
            }).find("x.json: model file field 'weights' must be a JSON object"),
            std::string::npos);
  EXPECT_NE(message([] { WeightsReader("{", "y.json"); }).find("y.json: the weights are not valid JSON"),
            std::string::npos);
}

TEST(ModelSeam, BadClassFieldsAreLocatedErrors) {
  const std::string text = ReadFile(test::SourceDir() + kPaperModel);
  auto with = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos);
    return t.replace(at, from.size(), to);
  };
  const std::string cases[][2] = {
      {with("\"format\": \"issmpc-lstm\"", "\"format\": \"issmpc-lstm\", \"class\": \"gru\""),
       "must be \"lstm\" in an issmpc-lstm file"},
      {with("\"format\": \"issmpc-lstm\"", "\"format\": \"issmpc-model\", \"class\": \"lstn\""), "did you mean 'lstm'"},
      {with("\"format\": \"issmpc-lstm\"", "\"format\": \"issmpc-model\""), "field 'class' is missing"},
      {with("\"format\": \"issmpc-lstm\"", "\"format\": \"issmpc-model\", \"class\": \"lstm\""),
       "field 'layers' is missing"},
  };
  for (const auto& c : cases) {
    try {
      ParseAnyModelFile(c[0], "m.json", test::BuildRegistry());
      ADD_FAILURE() << "accepted; expected: " << c[1];
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(c[1]), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("m.json"), std::string::npos) << e.what();
    }
  }
}

TEST(ModelSeam, ImportedAuthorsGruIsCertifiedWithThePublishedFigures) {
  ISSMPC_REQUIRE_SHARED_DATA(authors, "gru_ph10s_authors.json");
  const std::string dir = test::TempDir("model-seam-import");
  const std::string out = dir + "/gru.json";
  const std::string cmd =
      "python3 " + test::SourceDir() + "/scripts/import-ssnet-gru " + authors + " " + out + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const ModelFile f = LoadAnyModelFile(out, test::BuildRegistry());
  ASSERT_EQ(f.model_class, "gru");
  EXPECT_TRUE(f.model->shape().layers == std::vector<int>{8});
  // The authors' published GRU (docs/models.md): ν_ISS = +4.526, ν_δISS ≈ +3.03·10⁴, neither holds.
  const ModelCertificate c = f.model->Certify(1.0);
  ASSERT_EQ(c.residuals.size(), 1);
  EXPECT_NEAR(c.residuals[0], 30252.689924004706, 1e-9 * 30252.7);
  EXPECT_FALSE(c.iss);
  EXPECT_FALSE(c.delta_iss);
  EXPECT_NE(c.json.find("\"iss_residual\":4.5261807608933"), std::string::npos) << c.json;
  // Its normalisation is the scalers' (u_n = (q3 − 14.75)/2.25).
  EXPECT_DOUBLE_EQ(f.normalization.u_min[0], 12.5);
  EXPECT_DOUBLE_EQ(f.normalization.u_max[0], 17.0);
}

}  // namespace
}  // namespace issmpc
