#include "issmpc/dataset.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {
namespace {

constexpr Split kAllSplits[] = {Split::kTrain, Split::kValidation, Split::kTest};

std::string Plural(Eigen::Index n, const char* word) { return std::to_string(n) + " " + word + (n == 1 ? "" : "s"); }

// Checks that a signal with `channels` columns (or entries) fits the normalisation's `lo`/`hi`.
void CheckChannels(Eigen::Index channels, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, const char* what) {
  if (lo.size() != hi.size() || channels != lo.size()) {
    throw InputError(std::string("normalisation of ") + what + " has " + std::to_string(lo.size()) + " min and " +
                     std::to_string(hi.size()) + " max values but the signal has " + Plural(channels, "column") +
                     " (fit the normalisation first, one value per channel)");
  }
}

// The two affine maps of eq. (model:bound_u) per channel j; every form (matrix, sample) uses these,
// so they agree bit for bit.
double ToNormalized(double v, double lo, double hi) { return (v - lo) * (2.0 / (hi - lo)) - 1.0; }
double ToPhysical(double v_n, double lo, double hi) { return (v_n + 1.0) * (0.5 * (hi - lo)) + lo; }

Eigen::MatrixXd Normalize(const Eigen::MatrixXd& v, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                          const char* what) {
  CheckChannels(v.cols(), lo, hi, what);
  Eigen::MatrixXd out(v.rows(), v.cols());
  for (Eigen::Index j = 0; j < v.cols(); ++j) {
    for (Eigen::Index k = 0; k < v.rows(); ++k) out(k, j) = ToNormalized(v(k, j), lo(j), hi(j));
  }
  return out;
}

Eigen::MatrixXd Denormalize(const Eigen::MatrixXd& v_n, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                            const char* what) {
  CheckChannels(v_n.cols(), lo, hi, what);
  Eigen::MatrixXd out(v_n.rows(), v_n.cols());
  for (Eigen::Index j = 0; j < v_n.cols(); ++j) {
    for (Eigen::Index k = 0; k < v_n.rows(); ++k) out(k, j) = ToPhysical(v_n(k, j), lo(j), hi(j));
  }
  return out;
}

void NormalizeSample(const Eigen::VectorXd& v, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, const char* what,
                     Eigen::VectorXd* out) {
  CheckChannels(v.size(), lo, hi, what);
  out->resize(v.size());
  for (Eigen::Index j = 0; j < v.size(); ++j) (*out)[j] = ToNormalized(v[j], lo[j], hi[j]);
}

void DenormalizeSample(const Eigen::VectorXd& v_n, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                       const char* what, Eigen::VectorXd* out) {
  CheckChannels(v_n.size(), lo, hi, what);
  out->resize(v_n.size());
  for (Eigen::Index j = 0; j < v_n.size(); ++j) (*out)[j] = ToPhysical(v_n[j], lo[j], hi[j]);
}

bool RangeValid(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  if (lo.size() == 0 || lo.size() != hi.size()) return false;
  for (Eigen::Index i = 0; i < lo.size(); ++i) {
    if (!std::isfinite(lo(i)) || !std::isfinite(hi(i)) || !(hi(i) > lo(i))) return false;
  }
  return true;
}

std::string Quoted(const std::vector<std::string>& names) {
  std::string s;
  for (size_t i = 0; i < names.size(); ++i) s += (i ? ", '" : "'") + names[i] + "'";
  return s;
}

// Reports the first non-finite value of `m` (a T × n matrix of experiment `e`), if any.
void CheckFinite(const Eigen::MatrixXd& m, const std::string& where, const std::string& variable,
                 const std::vector<std::string>& names, const char* kind) {
  // Column-major walk, but report the earliest sample over all channels.
  Eigen::Index bad_row = -1, bad_col = -1;
  for (Eigen::Index j = 0; j < m.cols(); ++j) {
    for (Eigen::Index k = 0; k < m.rows() && (bad_row < 0 || k < bad_row); ++k) {
      if (!std::isfinite(m(k, j))) {
        bad_row = k;
        bad_col = j;
        break;
      }
    }
  }
  if (bad_row < 0) return;
  const double v = m(bad_row, bad_col);
  const std::string what = std::isnan(v) ? "NaN" : (v > 0 ? "+Inf" : "-Inf");
  const std::string name = bad_col < static_cast<Eigen::Index>(names.size()) ? names[bad_col] : "?";
  throw InputError(where + variable + " is " + what + " at sample " + std::to_string(bad_row) + " (" + kind + " '" +
                   name + "'" + (m.cols() > 1 ? ", column " + std::to_string(bad_col) : std::string()) + ")");
}

}  // namespace

// Used in messages for every format, so a problem reads the same whichever file it came from.
const char* MatSuffix(Split split) {
  switch (split) {
    case Split::kTrain:
      return "train";
    case Split::kValidation:
      return "val";
    case Split::kTest:
      return "test";
  }
  return "?";
}

const char* ToString(Split split) {
  switch (split) {
    case Split::kTrain:
      return "train";
    case Split::kValidation:
      return "validation";
    case Split::kTest:
      return "test";
  }
  return "?";
}

Eigen::MatrixXd Normalization::NormalizeU(const Eigen::MatrixXd& u) const { return Normalize(u, u_min, u_max, "u"); }
Eigen::MatrixXd Normalization::NormalizeY(const Eigen::MatrixXd& y) const { return Normalize(y, y_min, y_max, "y"); }
Eigen::MatrixXd Normalization::DenormalizeU(const Eigen::MatrixXd& u_n) const {
  return Denormalize(u_n, u_min, u_max, "u");
}
Eigen::MatrixXd Normalization::DenormalizeY(const Eigen::MatrixXd& y_n) const {
  return Denormalize(y_n, y_min, y_max, "y");
}
void Normalization::NormalizeU(const Eigen::VectorXd& u, Eigen::VectorXd* u_n) const {
  NormalizeSample(u, u_min, u_max, "u", u_n);
}
void Normalization::NormalizeY(const Eigen::VectorXd& y, Eigen::VectorXd* y_n) const {
  NormalizeSample(y, y_min, y_max, "y", y_n);
}
void Normalization::DenormalizeU(const Eigen::VectorXd& u_n, Eigen::VectorXd* u) const {
  DenormalizeSample(u_n, u_min, u_max, "u", u);
}
void Normalization::DenormalizeY(const Eigen::VectorXd& y_n, Eigen::VectorXd* y) const {
  DenormalizeSample(y_n, y_min, y_max, "y", y);
}
bool Normalization::valid() const { return RangeValid(u_min, u_max) && RangeValid(y_min, y_max); }

const std::vector<Experiment>& Dataset::split(Split s) const {
  switch (s) {
    case Split::kTrain:
      return train;
    case Split::kValidation:
      return validation;
    case Split::kTest:
      return test;
  }
  return train;
}

std::vector<Experiment>& Dataset::split(Split s) {
  return const_cast<std::vector<Experiment>&>(static_cast<const Dataset&>(*this).split(s));
}

void Dataset::FitNormalization(const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max) {
  if (u_min.size() != num_inputs() || u_max.size() != num_inputs()) {
    throw InputError("input range: u_min has " + std::to_string(u_min.size()) + " and u_max has " +
                     std::to_string(u_max.size()) + " values but the data set has " + Plural(num_inputs(), "input") +
                     " (" + Quoted(input_names) + ")");
  }
  for (int i = 0; i < num_inputs(); ++i) {
    if (!std::isfinite(u_min(i)) || !std::isfinite(u_max(i)) || !(u_max(i) > u_min(i))) {
      throw InputError("input range of '" + input_names[i] + "': [" + Num(u_min(i), 10) + ", " + Num(u_max(i), 10) +
                       "] is not a finite interval with max > min");
    }
  }
  // docs/paper-notes.md#normalisation: y is scaled by the measured training output only, so validation and test data
  // never leak into the model's normalisation.
  Eigen::VectorXd y_lo = Eigen::VectorXd::Constant(num_outputs(), std::numeric_limits<double>::infinity());
  Eigen::VectorXd y_hi = -y_lo;
  Eigen::Index samples = 0;
  for (const Experiment& e : train) {
    if (e.y.rows() == 0) continue;
    if (e.y.cols() != num_outputs()) {
      throw InputError("cannot fit the output normalisation: a training experiment has " +
                       Plural(e.y.cols(), "output column") + " but the data set has " +
                       Plural(num_outputs(), "output") + " (" + Quoted(output_names) + ")");
    }
    y_lo = y_lo.cwiseMin(e.y.colwise().minCoeff().transpose());
    y_hi = y_hi.cwiseMax(e.y.colwise().maxCoeff().transpose());
    samples += e.y.rows();
  }
  if (samples == 0) {
    throw InputError("cannot fit the output normalisation: the training split has no samples");
  }
  for (int i = 0; i < num_outputs(); ++i) {
    if (!std::isfinite(y_lo(i)) || !std::isfinite(y_hi(i))) {
      throw InputError("cannot fit the output normalisation: training output '" + output_names[i] +
                       "' contains NaN or Inf");
    }
    if (!(y_hi(i) > y_lo(i))) {
      throw InputError("cannot fit the output normalisation: training output '" + output_names[i] + "' is constant (" +
                       Num(y_lo(i), 10) + ")");
    }
  }
  normalization.u_min = u_min;
  normalization.u_max = u_max;
  normalization.y_min = y_lo;
  normalization.y_max = y_hi;
}

void Dataset::Validate(const std::string& source) const {
  const std::string src = source.empty() ? std::string("data set") : source;
  if (input_names.empty() || output_names.empty()) {
    throw InputError(src + ": the data set needs at least one input and one output name (has " +
                     std::to_string(input_names.size()) + " inputs, " + std::to_string(output_names.size()) +
                     " outputs)");
  }
  if (!std::isfinite(sample_time_s) || !(sample_time_s > 0.0)) {
    throw InputError(src + ": sample time " + Num(sample_time_s, 10) + " s must be positive and finite");
  }
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& experiments = split(s);
    if (experiments.empty()) {
      throw InputError(src + ": the " + ToString(s) +
                       " split is empty (a data set needs at least one experiment in each of the train, "
                       "validation and test splits)");
    }
    const std::string suffix = MatSuffix(s);
    const std::string u_var = "U_" + suffix, y_var = "Y_" + suffix, c_var = "Y_" + suffix + "_clean";
    for (size_t e = 0; e < experiments.size(); ++e) {
      const Experiment& x = experiments[e];
      const std::string where = src + ": " + ToString(s) + " experiment " + std::to_string(e) + ": ";
      if (x.u.rows() == 0 && x.y.rows() == 0) throw InputError(where + "the experiment has no samples");
      if (x.u.rows() != x.y.rows()) {
        throw InputError(where + u_var + " has " + std::to_string(x.u.rows()) + " samples but " + y_var + " has " +
                         std::to_string(x.y.rows()));
      }
      if (x.u.cols() != num_inputs()) {
        throw InputError(where + u_var + " has " + Plural(x.u.cols(), "column") + " but the data set has " +
                         Plural(num_inputs(), "input") + " (" + Quoted(input_names) + ")");
      }
      if (x.y.cols() != num_outputs()) {
        throw InputError(where + y_var + " has " + Plural(x.y.cols(), "column") + " but the data set has " +
                         Plural(num_outputs(), "output") + " (" + Quoted(output_names) + ")");
      }
      if (x.y_clean.size() > 0 || x.y_clean.rows() > 0) {
        if (x.y_clean.rows() != x.y.rows()) {
          throw InputError(where + c_var + " has " + std::to_string(x.y_clean.rows()) + " samples but " + y_var +
                           " has " + std::to_string(x.y.rows()));
        }
        if (x.y_clean.cols() != num_outputs()) {
          throw InputError(where + c_var + " has " + Plural(x.y_clean.cols(), "column") + " but the data set has " +
                           Plural(num_outputs(), "output") + " (" + Quoted(output_names) + ")");
        }
      }
      CheckFinite(x.u, where, u_var, input_names, "input");
      CheckFinite(x.y, where, y_var, output_names, "output");
      CheckFinite(x.y_clean, where, c_var, output_names, "output");
    }
  }
}

SplitSummary Summarize(const std::vector<Experiment>& experiments) {
  SplitSummary s;
  s.experiments = static_cast<int>(experiments.size());
  for (const Experiment& e : experiments) {
    if (e.u.rows() == 0) continue;
    const Eigen::VectorXd u_lo = e.u.colwise().minCoeff().transpose();
    const Eigen::VectorXd u_hi = e.u.colwise().maxCoeff().transpose();
    if (s.samples == 0 || s.u_min.size() != u_lo.size()) {
      s.u_min = u_lo;
      s.u_max = u_hi;
    } else {
      s.u_min = s.u_min.cwiseMin(u_lo);
      s.u_max = s.u_max.cwiseMax(u_hi);
    }
    if (e.y.rows() > 0) {
      const Eigen::VectorXd y_lo = e.y.colwise().minCoeff().transpose();
      const Eigen::VectorXd y_hi = e.y.colwise().maxCoeff().transpose();
      if (s.y_min.size() != y_lo.size()) {
        s.y_min = y_lo;
        s.y_max = y_hi;
      } else {
        s.y_min = s.y_min.cwiseMin(y_lo);
        s.y_max = s.y_max.cwiseMax(y_hi);
      }
    }
    s.samples += e.num_samples();
  }
  return s;
}

}  // namespace issmpc
