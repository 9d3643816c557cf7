#pragma once
// (includes libtorch) Float64 tensor literals for the loss-math tests' hand-computed values.

#include <torch/types.h>

#include <initializer_list>
#include <vector>

namespace rhp::heuristic::test_tensors {

/// [n] from values.
inline torch::Tensor d(std::initializer_list<double> values) {
  return torch::tensor(std::vector<double>(values), torch::kFloat64);
}
/// [rows, n] from rows of equal length.
inline torch::Tensor d2(std::initializer_list<std::initializer_list<double>> rows) {
  std::vector<torch::Tensor> out;
  for (auto r : rows) out.push_back(d(r));
  return torch::stack(out);
}
/// Element i of a [n] tensor.
inline double at(const torch::Tensor& t, int64_t i) {
  return t[i].item<double>();
}

}  // namespace rhp::heuristic::test_tensors
