#pragma once
// Internal to the data layer: the one place that calls MATIO (the data set's .mat files,
// dataset_mat.cpp, and the signals of signal_io.cpp go through it). MATIO keeps global state (its log
// callback) and HDF5, behind v7.3 files, is built without thread safety, so every use of MATIO holds
// one process-wide lock: a MatioReader for its whole lifetime, WriteMatV5 for the whole write.
#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace issmpc::internal {

/// One variable of a .mat file as MATIO read it, in MATIO-free terms.
struct MatVariable {
  std::string class_name;         ///< MATLAB class: "double", "int32", "char", "cell", "struct", …
  bool is_double = false;         ///< the class is double (real or complex)
  bool is_complex = false;        ///< complex values
  bool is_logical = false;        ///< flagged logical
  std::vector<std::size_t> dims;  ///< one entry per dimension; empty when MATIO gave none
  bool has_data = false;          ///< MATIO handed back a data buffer
  /// For a real double (is_double, not is_complex): its values in column-major order when the file
  /// holds all ElementCount of them; empty otherwise.
  std::vector<double> values;

  /// Sets `*count` to the product of `dims` (1 for none) and returns true, or returns false when that
  /// many doubles would not fit in memory's address range (dimensions no real file has).
  bool ElementCount(std::size_t* count) const;
  /// The variable's kind as messages name it: "10×1 double", "10×1 complex double", "3×2 int32".
  std::string Describe() const;
};

/// A .mat file open for reading; holds the MATIO lock from construction to destruction, so keep it no
/// longer than the reading takes, and open no other .mat file (reader or writer) in the same thread
/// while it is open (the lock is not recursive).
class MatioReader {
 public:
  /// Waits for the MATIO lock, checks the file with InspectMatFile before MATIO sees it, opens it and
  /// reads its list of variables. Throws InputError: what InspectMatFile throws, and "<path>: not a
  /// MATLAB .mat file or corrupt (…)" when MATIO cannot open it, when HDF5 cannot read a v7.3 file, or
  /// when MATIO lists fewer variables than the v5 file holds.
  explicit MatioReader(const std::string& path);
  ~MatioReader();
  MatioReader(const MatioReader&) = delete;
  MatioReader& operator=(const MatioReader&) = delete;

  const std::string& path() const;
  /// The names of the variables, in file order.
  const std::vector<std::string>& names() const;
  bool Has(const std::string& name) const;
  /// Reads the variable `name`, one of names(); throws "<path>: not a MATLAB .mat file or corrupt
  /// (variable '<name>' cannot be read…)" when MATIO cannot read it.
  MatVariable Read(const std::string& name);
  /// Throws InputError "<path>: not a MATLAB .mat file or corrupt (<detail>[; MATIO: <its last error>])".
  [[noreturn]] void ThrowCorrupt(const std::string& detail) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A named real double array to write to a .mat file: a matrix, or any number of dimensions.
struct MatMatrix {
  /// A matrix (two dimensions, rows × cols).
  MatMatrix(std::string variable_name, const Eigen::MatrixXd& m);
  /// An array of `dimensions` (at least two) with its values in column-major order (their product).
  MatMatrix(std::string variable_name, std::vector<std::size_t> dimensions, std::vector<double> column_major);
  std::string name;
  std::vector<std::size_t> dims;
  std::vector<double> values;
};

/// Writes `variables`, in this order, to `path` as a zlib-compressed MAT v5 file, atomically (a
/// temporary file, then a rename), holding the MATIO lock. Throws std::invalid_argument for an array
/// whose values do not fill its dimensions, std::runtime_error "cannot write <path>: …" when MATIO
/// fails; the temporary file is removed and `path` is left as it was.
void WriteMatV5(const std::string& path, const std::vector<MatMatrix>& variables);

}  // namespace issmpc::internal
