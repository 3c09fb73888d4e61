#include "efflow/sim/ik.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <mutex>

namespace efflow::sim {

const PandaModel& PandaModel::standard() {
  static const PandaModel model;
  return model;
}

Eigen::Isometry3d panda_tcp_pose(const PandaModel& m, const Vector7d& q) {
  return panda_tcp<double>(m, q.data());
}

namespace {

// Residuals: position (3), rotation-matrix difference (9), rest posture (7).
struct PoseResidual {
  const PandaModel* model;
  Eigen::Vector3d target_p;
  Eigen::Matrix3d target_r;
  IkOptions options;

  template <class T>
  bool operator()(const T* q, T* residual) const {
    const Eigen::Transform<T, 3, Eigen::Isometry> tcp = panda_tcp<T>(*model, q);
    for (int i = 0; i < 3; ++i)
      residual[i] = T(options.position_weight) * (tcp.translation()(i) - T(target_p(i)));
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r)
        residual[3 + 3 * c + r] =
            T(options.orientation_weight) * (tcp.linear()(r, c) - T(target_r(r, c)));
    for (int i = 0; i < 7; ++i)
      residual[12 + i] = T(options.rest_weight) * (q[i] - T(model->q_rest(i)));
    return true;
  }
};

// Ceres logs through glog, which writes to stderr until initialised: a solve that fails on a
// NaN target prints "E... Terminating: Residual and Jacobian evaluation failed" and more,
// though IkResult already says the solve failed. Initialised once, to no files and FATAL
// only, unless the program has set glog up itself.
void quiet_glog() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (google::IsGoogleLoggingInitialized()) return;
    FLAGS_logtostderr = true;
    FLAGS_minloglevel = google::GLOG_FATAL;
    google::InitGoogleLogging("efflow");
  });
}

}  // namespace

PandaIk::PandaIk(const PandaModel& model, IkOptions options) : model_(model), options_(options) {
  quiet_glog();
}

IkResult PandaIk::solve(const Eigen::Isometry3d& target, const Vector7d& q_start) const {
  IkResult result;
  double q[7];
  for (int i = 0; i < 7; ++i) {
    // Keep the start strictly inside the bounds; Ceres rejects infeasible starts.
    q[i] = std::clamp(q_start(i), model_.q_min[i] + 1e-6, model_.q_max[i] - 1e-6);
  }
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  auto* cost = new ceres::AutoDiffCostFunction<PoseResidual, 19, 7>(
      new PoseResidual{&model_, target.translation(), target.linear(), options_});
  problem.AddResidualBlock(cost, nullptr, q);
  for (int i = 0; i < 7; ++i) {
    problem.SetParameterLowerBound(q, i, model_.q_min[i]);
    problem.SetParameterUpperBound(q, i, model_.q_max[i]);
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options_.max_iterations;
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  for (int i = 0; i < 7; ++i) result.q(i) = q[i];
  const Eigen::Isometry3d reached = panda_tcp_pose(model_, result.q);
  result.position_error_m = (reached.translation() - target.translation()).norm();
  result.rotation_error_rad =
      Eigen::AngleAxisd(reached.linear().transpose() * target.linear()).angle();
  result.iterations = static_cast<int>(summary.iterations.size());
  result.ok = result.position_error_m <= options_.position_tolerance_m &&
              result.rotation_error_rad <= options_.rotation_tolerance_rad;
  return result;
}

}  // namespace efflow::sim
