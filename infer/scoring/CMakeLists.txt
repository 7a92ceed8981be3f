# sed_scoring: what a model says about itself (ModelInfo), the Scorer interface the sessions call,
# and the Eigen fast path, which reads a model's tensors as plain data. No LibTorch.
sed_library(sed_scoring model_info.cc scorer.cc fast_scorer.cc)
target_link_libraries(sed_scoring PUBLIC sed_features sed_kernel nlohmann_json::nlohmann_json Eigen3::Eigen)
