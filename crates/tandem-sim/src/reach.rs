//! Reachability of end-effector poses by the arm (the Panda by default): damped-least-squares inverse kinematics
//! (Wampler 1986; Buss 2004, "Introduction to inverse kinematics with Jacobian transpose,
//! pseudoinverse and damped least squares methods"), `dq = J^T (J J^T + lambda^2 I)^-1 e` with the
//! pose error `e = [p* - p; log(q* q^-1)]`, joint limits enforced by clamping, and a null-space pull
//! towards a posture. Used to check that the teacher's demonstrations are feasible for the arm.

use crate::geom::{Pose, angle_between};
use crate::teacher::Demo;
use nalgebra::{Matrix6, Vector6};
use serde::{Deserialize, Serialize};
use tandem_control::{ArmModel, Vector7, orientation_error};

/// The outcome of an inverse-kinematics solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkResult {
    /// Joint angles found (within the joint limits), rad.
    pub q: [f64; 7],
    /// Remaining position error, metres.
    pub pos_err: f64,
    /// Remaining orientation error, radians.
    pub ang_err: f64,
    /// Whether the errors are below the tolerances (1 mm, 1 degree).
    pub converged: bool,
}

/// Position tolerance of [`solve_ik`], metres.
pub const IK_POS_TOL: f64 = 1e-3;
/// Orientation tolerance of [`solve_ik`], radians (1 degree).
pub const IK_ANG_TOL: f64 = 0.017_453_292_519_943_295;

/// Solves the inverse kinematics of `target` from `q0` (see the module doc), at most `max_iter`
/// iterations; limits are kept `margin` rad inside the joint limits.
pub fn solve_ik(
    model: &mut ArmModel,
    target: &Pose,
    q0: &Vector7,
    max_iter: usize,
    margin: f64,
) -> IkResult {
    let lim = model.robot.limits;
    let mut lo = lim.q_min.add_scalar(margin);
    let mut hi = lim.q_max.add_scalar(-margin);
    // The inert entries of a shorter arm stay at 0.
    for i in model.dof()..lo.len() {
        lo[i] = 0.0;
        hi[i] = 0.0;
    }
    let mut q = q0.sup(&lo).inf(&hi);
    let posture = model.robot.home;
    let lambda2 = 1e-4;
    let mut errors = |q: &Vector7| {
        let (pose, jacobian) = model.pose_and_jacobian(q);
        let ep = target.translation.vector - pose.translation.vector;
        let er = orientation_error(&target.rotation, &pose.rotation);
        (pose, jacobian, ep, er)
    };
    for _ in 0..max_iter {
        let (_, j, ep, er) = errors(&q);
        if ep.norm() < 0.5 * IK_POS_TOL && er.norm() < 0.5 * IK_ANG_TOL {
            break;
        }
        let e = Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
        let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * lambda2;
        let Some(ch) = jjt.cholesky() else { break };
        let y = ch.solve(&e);
        let dq_task = j.transpose() * y;
        // Null-space pull towards the posture: (I - J^T (J J^T)^-1 J) k (q_n - q).
        let z = (posture - q) * 0.1;
        let dq_null = z - j.transpose() * ch.solve(&(j * z));
        let mut dq = dq_task + dq_null;
        let n = dq.amax();
        if n > 0.3 {
            dq *= 0.3 / n;
        }
        q = (q + dq).sup(&lo).inf(&hi);
    }
    let (pose, _, ep, _) = errors(&q);
    let ang = angle_between(&target.rotation, &pose.rotation);
    let pos = ep.norm();
    IkResult {
        q: q.into(),
        pos_err: pos,
        ang_err: ang,
        converged: pos < IK_POS_TOL && ang < IK_ANG_TOL && q.iter().all(|x| x.is_finite()),
    }
}

/// Checks that every `stride`-th sample (and the last) of a demonstration is reachable, warm-starting
/// each solve from the previous one (first from the ready pose). Returns the first unreachable
/// sample's index and IK result, or `Ok(())`.
pub fn check_demo_reachable(
    model: &mut ArmModel,
    demo: &Demo,
    stride: usize,
) -> Result<(), (usize, IkResult)> {
    let mut q = model.robot.home;
    let n = demo.len();
    let stride = stride.max(1);
    let idx = (0..n)
        .step_by(stride)
        .chain(std::iter::once(n.saturating_sub(1)));
    for (i, j) in idx.enumerate() {
        let target = crate::geom::pose(demo.pos[j], demo.quat[j]);
        let r = solve_ik(model, &target, &q, if i == 0 { 500 } else { 100 }, 0.05);
        if !r.converged {
            return Err((j, r));
        }
        q = Vector7::from(r.q);
    }
    Ok(())
}
