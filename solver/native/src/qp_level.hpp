// One priority level's QP in native code: piqp's dense solver (C++, header-only, from the piqp
// sdist of the version the Python path calls), with the settings of solver/control/qp.py.
//
//     minimise    1/2 x^T H x + g^T x
//     subject to  A x = b,  l <= C x <= u,  lb <= x <= ub
//
// Kept in a translation unit of its own (qp_level.cpp, no Pinocchio headers): it compiles beside
// tick.cpp in parallel, and tick.cpp needs only this declaration.
#pragma once

#include <Eigen/Core>

namespace taskspec {

// How a level's QP went: as QPBackend.solve does it in Python, piqp with PIQP_PRIMARY, then
// (on failure) once more with PIQP_RETRY.
enum class QPOutcome { SOLVED = 0, SOLVED_ON_RETRY = 1, FAILED = 2, UNAVAILABLE = 3 };

// Solve; x is written on SOLVED / SOLVED_ON_RETRY. A, C may have zero rows (then b, l, u are not
// read). UNAVAILABLE: the extension was built without piqp's headers (the Python QP runs instead).
QPOutcome solve_qp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
                   const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
                   const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
                   Eigen::VectorXd& x);

// The piqp version compiled in ("" without it): the Python path's piqp must be the same version for
// the two paths to agree to round-off (solver/control/native_stage.py checks).
const char* piqp_version();

}  // namespace taskspec
