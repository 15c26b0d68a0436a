#pragma once
// Framework-internal (not installed): scratch for the allocation-free steps of the model classes
// (gru.cpp, lstm.cpp's stacking block, stacked_model.cpp).
#include <Eigen/Core>

namespace issmpc {

/// `size` doubles of scratch: a stack array of `Capacity` doubles when it suffices, else a heap vector.
template <int Capacity>
class WorkBuffer {
 public:
  explicit WorkBuffer(Eigen::Index size) {
    if (size > Capacity) {
      heap_.resize(size);
      data_ = heap_.data();
    }
  }
  WorkBuffer(const WorkBuffer&) = delete;
  WorkBuffer& operator=(const WorkBuffer&) = delete;
  double* data() { return data_; }

 private:
  double stack_[Capacity];
  Eigen::VectorXd heap_;
  double* data_ = stack_;
};

}  // namespace issmpc
