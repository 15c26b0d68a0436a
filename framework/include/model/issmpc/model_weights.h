#pragma once
// The "weights" object of a model file (issmpc/model_file.h), read and written by a model class's
// LoadWeights / WeightsJson (issmpc/model.h) without a JSON library of its own: named matrices (lists
// of rows) and vectors (lists of numbers). Every error is an InputError that names the file and the
// field — "<source>: model file field 'weights.<name>' must be a list of 8 rows of 1" — as for the
// classes in the tree, so a plugin written out of tree reports bad files the same way.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace issmpc {

class WeightsReader {
 public:
  /// Parses the object; InputError naming `source` when it is not valid JSON or not an object.
  WeightsReader(const std::string& weights_json, const std::string& source);
  ~WeightsReader();
  WeightsReader(const WeightsReader&) = delete;
  WeightsReader& operator=(const WeightsReader&) = delete;

  /// The matrix `name`: `rows` lists of `cols` finite numbers.
  Eigen::MatrixXd Matrix(const std::string& name, int rows, int cols) const;
  /// The vector `name`: a list of `size` finite numbers.
  Eigen::VectorXd Vector(const std::string& name, int size) const;
  /// The list `name` of `count` JSON objects, each as JSON text (e.g. a stack's layers, each read by
  /// its own class): "... field 'weights.<name>' must list the weights of the <count> layers".
  std::vector<std::string> Objects(const std::string& name, int count) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class WeightsWriter {
 public:
  WeightsWriter();
  ~WeightsWriter();
  WeightsWriter(const WeightsWriter&) = delete;
  WeightsWriter& operator=(const WeightsWriter&) = delete;

  void Matrix(const std::string& name, const Eigen::MatrixXd& m);
  void Vector(const std::string& name, const Eigen::VectorXd& v);
  /// A list of JSON objects (each a valid JSON object's text, e.g. a layer's WeightsJson()).
  void Objects(const std::string& name, const std::vector<std::string>& objects_json);
  /// The object as JSON text; WeightsReader of it reads back the same numbers, bit for bit.
  std::string Json() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace issmpc
