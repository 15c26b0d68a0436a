// Writes the generated part of the fuzz seed corpus into <out>/<target>/: small data sets (.mat and
// .csv, through SaveDataset), small signals (.csv through WriteCsv) and a small model file (through
// SaveModelFile), so the seeds are exactly what the framework's own writers produce. The scenario and
// model-file seeds from scenarios/ and tests/fixtures/ are copied by scripts/fuzz.
//   make_fuzz_corpus <out>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/lstm_io.h"
#include "issmpc/rng.h"
#include "issmpc/signal_io.h"

namespace {

using issmpc::Dataset;
using issmpc::Experiment;

// One experiment of `samples` samples: a random input in [12.5, 17] (q3 of the pH plant) held for a
// few samples, and an output in the pH range; `clean` adds a noise-free output.
Experiment MakeExperiment(issmpc::Rng& rng, int samples, bool clean) {
  Experiment e;
  e.u.resize(samples, 1);
  e.y.resize(samples, 1);
  double level = rng.Uniform(12.5, 17.0);
  for (int k = 0; k < samples; ++k) {
    if (k % 4 == 0) level = rng.Uniform(12.5, 17.0);
    e.u(k, 0) = level;
    e.y(k, 0) = 5.9 + (level - 12.5) / 4.5 * 3.3 + rng.Uniform(-0.02, 0.02);
  }
  if (clean) e.y_clean = e.y.array() + 0.01;
  return e;
}

Dataset MakeDataset(std::uint64_t seed, int experiments_per_split, int samples, bool clean) {
  issmpc::Rng rng(seed);
  Dataset d;
  d.sample_time_s = 10.0;
  d.input_names = {"q3"};
  d.output_names = {"pH"};
  for (int e = 0; e < experiments_per_split; ++e) {
    d.train.push_back(MakeExperiment(rng, samples, clean));
    d.validation.push_back(MakeExperiment(rng, samples, clean));
    d.test.push_back(MakeExperiment(rng, samples, clean));
  }
  d.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  return d;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_fuzz_corpus <output folder>\n");
    return 2;
  }
  namespace fs = std::filesystem;
  const fs::path out = argv[1];
  try {
    for (const char* target : {"dataset_mat", "dataset_csv", "model_file"}) fs::create_directories(out / target);
    int n = 0;
    for (const bool clean : {false, true}) {
      for (const int experiments : {1, 2}) {
        const Dataset d = MakeDataset(static_cast<std::uint64_t>(++n), experiments, 12, clean);
        const std::string stem = "generated_" + std::to_string(experiments) + (clean ? "_clean" : "");
        issmpc::SaveDataset(d, (out / "dataset_mat" / (stem + ".mat")).string());
        issmpc::SaveDataset(d, (out / "dataset_csv" / (stem + ".csv")).string());
      }
    }
    // Plain signals, as `issmpc simulate` replays them.
    Eigen::MatrixXd signal(8, 2);
    for (int k = 0; k < 8; ++k) signal.row(k) << 10.0 * k, 12.5 + 0.5 * k;
    issmpc::WriteCsv((out / "dataset_csv" / "signal.csv").string(), {"t_s", "q3"}, signal);
    // A small certified model (weights shrunk until δISS, as TrainingProblem::InitialModel does).
    issmpc::LstmModelFile file;
    file.model = issmpc::LstmModel::Random(2, 1, 1, 11, 0.5);
    for (int k = 0; k < 60 && !issmpc::Certify(file.model).delta_iss; ++k) {
      file.model.W *= 0.8;
      file.model.U *= 0.8;
      file.model.b *= 0.8;
    }
    file.normalization.u_min = Eigen::VectorXd::Constant(1, 12.5);
    file.normalization.u_max = Eigen::VectorXd::Constant(1, 17.0);
    file.normalization.y_min = Eigen::VectorXd::Constant(1, 5.9);
    file.normalization.y_max = Eigen::VectorXd::Constant(1, 9.2);
    file.input_names = {"q3"};
    file.output_names = {"pH"};
    file.metadata["trainer"] = "make_fuzz_corpus";
    issmpc::SaveModelFile(file, (out / "model_file" / "generated_nx2.json").string());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_fuzz_corpus: %s\n", e.what());
    return 1;
  }
  return 0;
}
