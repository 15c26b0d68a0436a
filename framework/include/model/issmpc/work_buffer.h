#pragma once
// Scratch for the allocation-free steps of the model classes (the LSTM, the GRU, the stacks; a class
// of the user's own may use it too): class-independent, so it is part of the model seam.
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
