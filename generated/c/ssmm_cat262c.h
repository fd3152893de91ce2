/* generated — do not edit.
 * Produced by ssmm derive (derive/emit/render.py) from template derive/emit/targets/c/model.h.j2.
 * Content hash (model file and the generated set): 35db27eff42eea0f72193a3697c2617f71ee302bc6207abd9660826176cc90ae
 *
 * Model cat262c: nq = 12, nv = 11, 6 bodies, 13 contact points.
 * Conventions: see generated/README.md.
 */
#ifndef SSMM_CAT262C_H
#define SSMM_CAT262C_H

#define SSMM_CAT262C_NQ 12
#define SSMM_CAT262C_NV 11
#define SSMM_CAT262C_NB 6
#define SSMM_CAT262C_NCONTACT 13
/* the simulator's state x = [q, v, u (2 per contact point), effect states] (state_derivative) */
#define SSMM_CAT262C_NX 49
#define SSMM_CAT262C_NEFFECT_STATES 0

/* forward_dynamics: vdot = dv/dt (ABA; base part: spatial acceleration in F1)  (768 operations)
 *   vdot: 11, row-major
 */
void ssmm_cat262c_forward_dynamics(const double *q, const double *v, const double *tau, const double *fext, const double *gravity, double *vdot);

/* mass_matrix: joint-space inertia H(q) (CRBA)  (407 operations)
 *   H: 11 x 11, row-major
 */
void ssmm_cat262c_mass_matrix(const double *q, double *H);

/* bias_forces: C(q, v): H vdot + C = [0; tau]  (734 operations)
 *   C: 11, row-major
 */
void ssmm_cat262c_bias_forces(const double *q, const double *v, const double *fext, const double *gravity, double *C);

/* inverse_dynamics: [base wrench; joint torques] for a given vdot (RNEA)  (834 operations)
 *   tau_full: 11, row-major
 */
void ssmm_cat262c_inverse_dynamics(const double *q, const double *v, const double *vdot, const double *fext, const double *gravity, double *tau_full);

/* forward_dynamics_split: the paper's split of vdot into velocity-product/torque/gravity part and one part per body's external force  (1099 operations)
 *   vdot_c: 11, row-major
 *   vdot_ext: 6 x 11, row-major
 */
void ssmm_cat262c_forward_dynamics_split(const double *q, const double *v, const double *tau, const double *fext, const double *gravity, double *vdot_c, double *vdot_ext);

/* contact_kinematics: world positions and velocities of all contact points  (1169 operations)
 *   p: 13 x 3, row-major
 *   pdot: 13 x 3, row-major
 */
void ssmm_cat262c_contact_kinematics(const double *q, const double *v, const double *ground, double *p, double *pdot);

/* contact_gaps: per contact point: depth below the ground (vertical) and velocity along the ground tangents t1, t2  (1740 operations)
 *   depth: 13, row-major
 *   vt: 13 x 2, row-major
 */
void ssmm_cat262c_contact_gaps(const double *q, const double *v, const double *ground, double *depth, double *vt);

/* contact_force: the compliant contact law at one point; batch over points with the leading axis  (121 operations)
 *   f: 3, row-major
 *   udot: 2, row-major
 *   fn: 1, row-major
 *   lam: 1, row-major
 */
void ssmm_cat262c_contact_force(const double *p, const double *pdot, const double *u, const double *ground, double *f, double *udot, double *fn, double *lam);

/* configuration_rate: dq/dt from q and v  (81 operations)
 *   qdot: 12, row-major
 */
void ssmm_cat262c_configuration_rate(const double *q, const double *v, double *qdot);

/* state_derivative: the simulator's right-hand side: x = [q, v, u] -> dx/dt, normal force per body, IMU specific force in F1  (3817 operations)
 *   xdot: 49, row-major
 *   fn: 6, row-major
 *   imu: 3, row-major
 *   lam: 13, row-major
 */
void ssmm_cat262c_state_derivative(const double *x, const double *tau, const double *fext, const double *gravity, const double *ground, double *xdot, double *fn, double *imu, double *lam);

/* control_dynamics: control model (smooth soft wheel-ground force, wheels lumped, no tangential states): xc = [pos, quat, manipulator joints, w, v, their rates] -> dxc/dt, wheel normal loads  (1304 operations)
 *   xcdot: 15, row-major
 *   fn: 4, row-major
 */
void ssmm_cat262c_control_dynamics(const double *xc, const double *tau, const double *payload, const double *fext, const double *gravity, const double *ground, double *xcdot, double *fn);

/* wheel_loads: control model: wheel normal loads f_n(xc) (the load-margin constraint)  (629 operations)
 *   fn: 4, row-major
 */
void ssmm_cat262c_wheel_loads(const double *xc, const double *ground, double *fn);

/* forward_dynamics_derivatives: ∂vdot/∂q (tangent space: q ⊕ δ, δ in the coordinates of v), ∂vdot/∂v, ∂vdot/∂tau, ∂vdot/∂fext of forward_dynamics (reverse-mode differentiation of its program)  (4903 operations)
 *   dvdot_dq: 11 x 11, row-major
 *   dvdot_dv: 11 x 11, row-major
 *   dvdot_dtau: 11 x 5, row-major
 *   dvdot_dfext: 11 x 36, row-major
 */
void ssmm_cat262c_forward_dynamics_derivatives(const double *q, const double *v, const double *tau, const double *fext, const double *gravity, double *dvdot_dq, double *dvdot_dv, double *dvdot_dtau, double *dvdot_dfext);

/* state_derivative_jacobian: Jacobian of the simulator's right-hand side (state_derivative: xdot) with respect to x = [q, v, u] (plain coordinates, the quaternion's four components) and tau, structural non-zeros in CSC order  (47058 operations)
 *   dxdot_dx: 999 structural non-zeros of a 49 x 49 matrix, CSC order (pattern below)
 *   dxdot_dtau: 40 structural non-zeros of a 49 x 5 matrix, CSC order (pattern below)
 */
void ssmm_cat262c_state_derivative_jacobian(const double *x, const double *tau, const double *fext, const double *gravity, const double *ground, double *dxdot_dx, double *dxdot_dtau);
/* dxdot_dx: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_COLPTR;) */
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NROWS 49
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NCOLS 49
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NNZ 999
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_COLPTR {0, 37, 74, 111, 154, 197, 240, 283, 296, 309, 322, 335, 348, 389, 430, 471, 511, 551, 591, 605, 619, 633, 647, 661, 674, 687, 700, 713, 726, 739, 752, 765, 778, 791, 804, 817, 830, 843, 856, 869, 882, 895, 908, 921, 934, 947, 960, 973, 986, 999}
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_ROWIND {12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 4, 5, 6, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 3, 5, 6, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 3, 4, 6, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 3, 4, 5, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 39, 40, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 41, 42, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 43, 44, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 45, 46, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 47, 48, 3, 4, 5, 6, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 3, 4, 5, 6, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 3, 4, 5, 6, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 0, 1, 2, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 7, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 39, 40, 8, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 41, 42, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 43, 44, 10, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 45, 46, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 47, 48, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 25, 26, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 25, 26, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 27, 28, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 27, 28, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 29, 30, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 29, 30, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 31, 32, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 31, 32, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 33, 34, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 33, 34, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 35, 36, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 35, 36, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 37, 38, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 37, 38, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 39, 40, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 39, 40, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 41, 42, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 41, 42, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 43, 44, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 43, 44, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 45, 46, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 45, 46, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 47, 48, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 47, 48}
/* dxdot_dtau: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_COLPTR;) */
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_NROWS 49
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_NCOLS 5
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_NNZ 40
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_COLPTR {0, 8, 16, 24, 32, 40}
#define SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_ROWIND {13, 15, 17, 18, 19, 20, 21, 22, 13, 15, 17, 18, 19, 20, 21, 22, 13, 15, 17, 18, 19, 20, 21, 22, 13, 15, 17, 18, 19, 20, 21, 22, 13, 15, 17, 18, 19, 20, 21, 22}

/* control_dynamics_jacobian: Jacobian of the control model's dynamics (control_dynamics: xcdot) with respect to xc and tau, structural non-zeros in CSC order  (12566 operations)
 *   dxcdot_dxc: 151 structural non-zeros of a 15 x 15 matrix, CSC order (pattern below)
 *   dxcdot_dtau: 32 structural non-zeros of a 15 x 5 matrix, CSC order (pattern below)
 */
void ssmm_cat262c_control_dynamics_jacobian(const double *xc, const double *tau, const double *payload, const double *fext, const double *gravity, const double *ground, double *dxcdot_dxc, double *dxcdot_dtau);
/* dxcdot_dxc: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DXC_COLPTR;) */
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DXC_NROWS 15
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DXC_NCOLS 15
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DXC_NNZ 151
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DXC_COLPTR {0, 7, 14, 21, 34, 47, 60, 73, 80, 91, 102, 113, 123, 133, 143, 151}
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DXC_ROWIND {8, 9, 10, 11, 12, 13, 14, 8, 9, 10, 11, 12, 13, 14, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 3, 5, 6, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 3, 4, 6, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13, 14, 8, 9, 10, 11, 12, 13, 14, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 8, 9, 10, 11, 12, 13, 14, 7, 8, 9, 10, 11, 12, 13, 14}
/* dxcdot_dtau: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DTAU_COLPTR;) */
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DTAU_NROWS 15
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DTAU_NCOLS 5
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DTAU_NNZ 32
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DTAU_COLPTR {0, 7, 14, 21, 28, 32}
#define SSMM_CAT262C_CONTROL_DYNAMICS_JACOBIAN_DXCDOT_DTAU_ROWIND {8, 9, 10, 11, 12, 13, 14, 8, 9, 10, 11, 12, 13, 14, 8, 9, 10, 11, 12, 13, 14, 8, 9, 10, 11, 12, 13, 14, 9, 11, 13, 14}

/* wheel_loads_jacobian: Jacobian of the control model's wheel loads (wheel_loads: fn) with respect to xc, structural non-zeros in CSC order  (1963 operations)
 *   dfn_dxc: 52 structural non-zeros of a 4 x 15 matrix, CSC order (pattern below)
 */
void ssmm_cat262c_wheel_loads_jacobian(const double *xc, const double *ground, double *dfn_dxc);
/* dfn_dxc: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_COLPTR;) */
#define SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_NROWS 4
#define SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_NCOLS 15
#define SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_NNZ 52
#define SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_COLPTR {0, 4, 8, 12, 16, 20, 24, 28, 28, 32, 36, 40, 44, 48, 52, 52}
#define SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_ROWIND {0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3}

/* contact_force_jacobian: Jacobian of the contact law's force (contact_force: f) with respect to p and pdot and u, structural non-zeros in CSC order  (538 operations)
 *   df_dp: 9 structural non-zeros of a 3 x 3 matrix, CSC order (pattern below)
 *   df_dpdot: 9 structural non-zeros of a 3 x 3 matrix, CSC order (pattern below)
 *   df_du: 6 structural non-zeros of a 3 x 2 matrix, CSC order (pattern below)
 */
void ssmm_cat262c_contact_force_jacobian(const double *p, const double *pdot, const double *u, const double *ground, double *df_dp, double *df_dpdot, double *df_du);
/* df_dp: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DP_COLPTR;) */
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DP_NROWS 3
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DP_NCOLS 3
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DP_NNZ 9
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DP_COLPTR {0, 3, 6, 9}
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DP_ROWIND {0, 1, 2, 0, 1, 2, 0, 1, 2}
/* df_dpdot: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DPDOT_COLPTR;) */
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DPDOT_NROWS 3
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DPDOT_NCOLS 3
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DPDOT_NNZ 9
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DPDOT_COLPTR {0, 3, 6, 9}
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DPDOT_ROWIND {0, 1, 2, 0, 1, 2, 0, 1, 2}
/* df_du: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DU_COLPTR;) */
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DU_NROWS 3
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DU_NCOLS 2
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DU_NNZ 6
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DU_COLPTR {0, 3, 6}
#define SSMM_CAT262C_CONTACT_FORCE_JACOBIAN_DF_DU_ROWIND {0, 1, 2, 0, 1, 2}

/* contact_linearization: the contact points' positions, velocities, depths and tangential velocities (as contact_kinematics and contact_gaps) and the Jacobians of the velocities with respect to v (pdot = J v, vt = J_t v), structural non-zeros in CSC order: the simulator's implicit step  (2746 operations)
 *   p: 13 x 3, row-major
 *   pdot: 13 x 3, row-major
 *   depth: 13, row-major
 *   vt: 13 x 2, row-major
 *   dpdot_dv: 249 structural non-zeros of a 39 x 11 matrix, CSC order (pattern below)
 *   dvt_dv: 166 structural non-zeros of a 26 x 11 matrix, CSC order (pattern below)
 */
void ssmm_cat262c_contact_linearization(const double *q, const double *v, const double *ground, double *p, double *pdot, double *depth, double *vt, double *dpdot_dv, double *dvt_dv);
/* dpdot_dv: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTACT_LINEARIZATION_DPDOT_DV_COLPTR;) */
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DPDOT_DV_NROWS 39
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DPDOT_DV_NCOLS 11
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DPDOT_DV_NNZ 249
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DPDOT_DV_COLPTR {0, 39, 78, 117, 156, 195, 234, 237, 240, 243, 246, 249}
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DPDOT_DV_ROWIND {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38}
/* dvt_dv: compressed sparse column pattern (initialisers: static const int colptr[] = SSMM_CAT262C_CONTACT_LINEARIZATION_DVT_DV_COLPTR;) */
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DVT_DV_NROWS 26
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DVT_DV_NCOLS 11
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DVT_DV_NNZ 166
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DVT_DV_COLPTR {0, 26, 52, 78, 104, 130, 156, 158, 160, 162, 164, 166}
#define SSMM_CAT262C_CONTACT_LINEARIZATION_DVT_DV_ROWIND {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25}

#endif
