"""The 21 closed-form expressions printed in Section 2 of the CAT 262 paper.

Source: /work/shared/papers/cat262_forward_dynamics.txt
(Aguilera, Torres-Torriti, Auat Cheein, "Forward Dynamics Equations for the
Caterpillar CAT 262 Skid-Steer Loader with Wheel-Ground Interactions").

Everything is transcribed LITERALLY AS PRINTED, including apparent misprints
(c1, s1, l1, tau1, w1, qd1z, duplicated terms, ...). Nothing is corrected
here; SUSPICIOUS lists the spots that look wrong and the reading chosen where
the printed text is structurally ambiguous.

Each string follows the paper term by term, one Python string fragment per
printed line, so it can be checked against the paper line by line.

Symbol names:  I_{x1} -> Ix1, I_{y6} -> Iy6, ...; omega_{1x} -> wx,
v_{1x} -> vx, \\dot q_6 -> qd6, n_{6ext x} -> n6x, f_{1ext z} -> f1z, ...
"""

import sympy

# --- symbols (all real) ------------------------------------------------------
_NAMES = (
    "m1 m6 l6 Ix1 Iy1 Iz1 Iy6 c6 s6 "
    "wx wy wz vx vy vz qd6 tau1 tau6 "
    "n6x n6y n6z f6x f6y f6z n1x n1y n1z f1x f1y f1z "
    # literal oddities, named as printed:
    "c1 s1 l1 "  # c_1, s_1, l_1 in qdd_6c
    "w1 "        # omega_1 with no component, a_1cz
    "qd1z"       # \dot q_{1z}, a_1cz
)
SYMBOLS = {n: sympy.Symbol(n, real=True) for n in _NAMES.split()}
(m1, m6, l6, Ix1, Iy1, Iz1, Iy6, c6, s6,
 wx, wy, wz, vx, vy, vz, qd6, tau1, tau6,
 n6x, n6y, n6z, f6x, f6y, f6z, n1x, n1y, n1z, f1x, f1y, f1z,
 c1, s1, l1, w1, qd1z) = SYMBOLS.values()

# --- the printed expressions -------------------------------------------------
PRINTED = {
    # alpha_{1cx}: first display after "the angular and linear components of
    # the acceleration due to the velocity-product terms". Printed as a
    # numerator "\left( ..." whose parenthesis is never closed, directly
    # followed by "\left( denominator \right)" with no "/" (see SUSPICIOUS).
    "alpha_1c_x": (
        "(c6**2*l6**2*m1*m6*wz*Iy6*wy + c6**2*l6**2*m1*m6*wz*Iy6*qd6"
        " - 2*m1*Iz1*m6*l6**2*c6**2*wz*qd6 - 2*wz*wy*c6**2*m1*Iz1*m6*l6**2"
        " + c6**2*m1*m6*l6**2*wz*wy*Iy1 - m1*m6*l6**2*c6*s6*wy*wx*Ix1"
        " + c6*l6**2*m6*m1*s6*wx*Iy6*wy + c6*l6**2*m6*s6*m1*wx*Iy6*qd6"
        " - c6*l6**2*m6*m1*Iz1*s6*wx*wy - 2*c6*l6**2*m6*m1*Iz1*s6*wx*qd6"
        " + c6*l6**2*m6*m1*s6*wy*wx*Iy1 + m1*Iz1*wz*m6*l6**2*wy"
        " + 2*m1*Iz1*wz*m6*l6**2*qd6 + 4*Iz1*m6*wz*Iy6*wy + 4*Iz1*m6*wz*Iy6*qd6"
        " - 4*wz*wy*Iz1**2*m6 + 4*wz*wy*Iz1*m6*Iy1 - 4*wz*wy*m1*Iz1**2"
        " + 4*wz*wy*m1*Iz1*Iy1 + 4*m1*Iz1*wz*Iy6*wy + 4*m1*Iz1*wz*Iy6*qd6"
        ") / "  # <- not printed: ")" and "/" inserted (chosen reading)
        "(-c6**2*m1*Iz1*m6*l6**2 + m1*c6**2*m6*l6**2*Ix1 + m1*Iz1*m6*l6**2"
        " + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # alpha_{1cy}: single-line display right after alpha_{1cx}.
    "alpha_1c_y": "-(wz*Ix1*wx - wx*Iz1*wz + tau1) / (Iy1)",
    # alpha_{1cz}: third display of the velocity-product block.
    "alpha_1c_z": (
        "(-2*m1*Ix1*c6*s6*wz*m6*l6**2*qd6 - m1*Ix1*c6*s6*wz*m6*l6**2*wy"
        " + m1*m6*l6**2*c6*s6*wz*wy*Iy1 - m1*m6*l6**2*c6*s6*wz*wy*Iz1"
        " + s6*m1*m6*l6**2*c6*wz*Iy6*qd6 + s6*m1*m6*l6**2*c6*wz*Iy6*wy"
        " + 4*m1*Ix1*wx*Iy6*wy + 4*m1*Ix1*wx*Iy6*qd6 + m1*m6*l6**2*wx*Iy6*wy"
        " + m1*m6*l6**2*wx*Iy6*qd6 + 2*wy*wx*m1*c6**2*m6*l6**2*Ix1"
        " + 2*m1*Ix1*c6**2*wx*m6*l6**2*qd6 - wy*wx*m1*c6**2*m6*l6**2*Iy1"
        " - 4*wy*wx*m1*Ix1**2 - 4*wy*wx*m6*Ix1**2 + 4*wy*wx*m1*Ix1*Iy1"
        " - wy*wx*m1*m6*l6**2*Ix1 + wy*wx*m1*m6*l6**2*Iy1"
        " + 4*wy*wx*m6*Ix1*Iy1 + 4*m6*Ix1*wx*Iy6*wy"
        " + 4*m6*Ix1*wx*Iy6*qd6 - m1*m6*l6**2*c6**2*wx*Iy6*wy"
        " - m1*m6*l6**2*c6**2*wx*Iy6*qd6) / (c6**2*m1*Iz1*m6*l6**2 - m1*c6**2*m6*l6**2*Ix1"
        " - m1*Iz1*m6*l6**2 - 4*Iz1*Ix1*m6 - 4*m1*Ix1*Iz1)"
    ),
    # a_{1cx}: fourth display ("-\frac{1}{2} \left( 8 I_{y6} m_1^2 ...").
    "a_1c_x": (
        "-1/2*(8*Iy6*m1**2*wy*vz - 16*Iy6*m6*m1*wz*vy - 8*Iy6*m6**2*vy*wz"
        " + 8*Iy6*m6**2*wy*vz - 8*Iy6*m1**2*wz*vy + 2*m1**2*m6*l6**2*wy*vz"
        " + 2*m6**2*l6**2*m1*wy*vz - 2*m1**2*m6*l6**2*wz*vy + 16*Iy6*m6*m1*wy*vz"
        " - 2*m6**2*l6**2*m1*wz*vy - 4*c6*Iy6*l6*m6**2*wz**2 - 4*l6*s6*tau1*m6**2"
        " - 4*c6*Iy6*l6*m6**2*wy**2 - 8*c6*Iy6*l6*m6**2*wy*qd6 - 4*c6*Iy6*l6*m6**2*qd6**2"
        " - 4*c6*Iy6*l6*m6*m1*qd6**2 - 4*c6*Iy6*l6*m6*m1*wz**2 - c6*l6**3*m6**2*m1*wx**2"
        " - 4*l6*s6*m1*tau1*m6 - 4*Iy6*l6*s6*m1*wz*wx*m6 + c6**3*l6**3*m6**2*m1*wx**2"
        " - 2*s6*m1*wz*wx*m6**2*l6**3*c6**2 - 4*c6*Iy6*l6*m6*m1*wy**2"
        " - 8*c6*Iy6*l6*m6*m1*wy*qd6 - 2*c6*l6**3*m6**2*m1*wy*qd6 - c6*l6**3*m6**2*m1*qd6**2"
        " - c6*l6**3*m6**2*m1*wx**2 - 4*Iy6*l6*s6*wz*wx*m6**2"
        " - c6**3*l6**3*m6**2*m1*wx**2) / (4*Iy6*m1**2 + 4*Iy6*m6**2 + 8*Iy6*m1*m6"
        " + m1*m6**2*l6**2 + m1**2*m6*l6**2)"
    ),
    # a_{1cy}: fifth display ("\left(-2 I_{z1} m_6 l_6 s_6 ...").
    "a_1c_y": (
        "(-2*Iz1*m6*l6*s6*wz*Iy6*wy + 4*Iz1*Ix1*m6*l6*s6*wz*qd6"
        " - 2*Iz1*m6*l6*s6*wz*wy*Iy1 + 2*Iz1*Ix1*m6*l6*s6*wz*wy"
        " + 2*Iz1**2*m6*l6*s6*wz*wy - 2*Iz1*m6*l6*s6*wz*Iy6*qd6"
        " + 4*m1*Iz1*Ix1*wx*vz - 4*m1*Iz1*Ix1*wz*vx + 2*c6*m6*l6*Ix1*wx*Iy6*qd6"
        " + 2*c6*m6*l6*Ix1*wx*Iy6*wy - 2*c6*m6*l6*Ix1**2*wy*wx"
        " - m1*Iz1*m6*l6**2*wz*vx + m1*Iz1*m6*l6**2*wx*vz - 4*Iz1*Ix1*m6*vx*wz"
        " + 4*Iz1*Ix1*m6*wx*vz - m1*c6**2*m6*l6**2*Ix1*wz*vx"
        " + m1*Iz1*c6**2*m6*l6**2*wz*vx + m1*c6**2*m6*l6**2*Ix1*wx*vz"
        " + 2*c6*m6*l6*Ix1*wy*wx*Iy1 - m1*Iz1*(c6)**2*m6*l6**2*wx*vz"
        " - 2*Iz1*Ix1*m6*l6*c6*wx*wy - 4*Iz1*Ix1*m6*l6*c6*wx*qd6) /"
        " (-c6**2*m1*Iz1*m6*l6**2 + m1*c6**2*m6*l6**2*Ix1 + m1*Iz1*m6*l6**2"
        " + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # a_{1cz}: sixth display ("\frac{1}{2} \Big( m_1 m_6^2 l_6^3 c_6^2
    # \omega_1^2 s_6 ..."). Printed with two surplus "\right)" at the end.
    "a_1c_z": (
        "1/2*(m1*m6**2*l6**3*c6**2*w1**2*s6 - 2*m1*m6**2*l6**3*wx*c6*wz"
        " + 4*m1*c6*m6*l6*tau1 + 8*Iy6*vx*wy*m1**2 - 8*Iy6*m1**2*wx*vy"
        " + 8*Iy6*m6**2*wy*vx - 2*m6**2*m1*l6**2*wx*vy + 2*m6**2*m1*l6**2*wy*vx"
        " + 16*Iy6*m6*m1*wy*vx - 16*Iy6*m6*m1*wx*vy"
        " + 2*m1*m6**2*l6**3*c6**3*wx*wz + 2*m1**2*m6*l6**2*wy*vx"
        " - 2*m1**2*m6*l6**2*wx*vy - 8*Iy6*m6**2*vy*wx - 2*m1*s6*m6**2*l6**3*wy*qd6"
        " - m1*s6*m6**2*l6**3*qd6**2 - m1*s6*m6**2*l6**3*wy**2 - s6*m1*m6**2*l6**3*wx**2"
        " - m1*s6*m6**2*l6**3*(c6)**2*wz**2 - 4*Iy6*m6**2*s6*l6*qd6**2"
        " - 8*Iy6*m6**2*s6*l6*wy*qd6 - 4*Iy6*m6**2*l6*wx*c6*wz - 4*Iy6*m1*s6*m6*l6*qd1z**2"
        " - 4*Iy6*m6**2*s6*l6*wy**2 - 8*Iy6*m1*s6*m6*l6*wy*qd6 - 4*Iy6*s6*m1*m6*l6*wx**2"
        " - 4*Iy6*s6*m6**2*l6*wx**2 - 4*Iy6*m1*m6*l6*wx*c6*wz + 4*m6**2*c6*l6*tau1) /"
        " (4*Iy6*m1**2 + 4*Iy6*m6**2 + 8*Iy6*m1*m6 + m1*m6**2*l6**2 + m1**2*m6*l6**2)"
        # printed "\right) \right)" surplus closers dropped
    ),
    # alpha_{1/6ext x}: first display after "due to the external forces on
    # the arm a_{1/6ext}".
    "alpha_16ext_x": (
        "(4*c6*m1*Iz1*n6x + 4*c6*Iz1*n6x*m6"
        " + 4*m1*Iz1*s6*n6z - 2*l6*m6*Iz1*s6*f6y + 4*m6*s6*Iz1*n6z"
        " + c6*l6**2*m6*m1*n6x) / (-c6**2*m1*Iz1*m6*l6**2 + m1*c6**2*m6*l6**2*Ix1"
        " + m1*Iz1*m6*l6**2 + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # alpha_{1/6ext y}: printed inline, "= 0".
    "alpha_16ext_y": "0",
    # alpha_{1/6ext z}: second display of the arm-force block.
    "alpha_16ext_z": (
        "-(m1*m6*l6**2*s6*n6x + 2*c6*m6*l6*Ix1*f6y"
        " - 4*m1*Ix1*c6*n6z + 4*Ix1*m6*s6*n6x - 4*Ix1*m6*c6*n6z"
        " + 4*m1*Ix1*s6*n6x) / (-c6**2*m1*Iz1*m6*l6**2 + m1*c6**2*m6*l6**2*Ix1"
        " + m1*Iz1*m6*l6**2 + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # a_{1/6ext x}: third display of the arm-force block.
    "a_16ext_x": (
        "(l6**2*m1*m6*s6*f6z + 4*c6*Iy6*m1*f6x + 4*Iy6*m6*s6*f6z"
        " + 2*l6*m6*m1*s6*n6y + 2*m6**2*s6*l6*n6y + 4*Iy6*m1*s6*f6z"
        " + 4*c6*Iy6*m6*f6x + m6**2*s6*f6z*l6**2 + c6*m1*m6*l6**2*f6x) /"
        " (4*Iy6*m1**2 + 4*Iy6*m6**2 + 8*Iy6*m1*m6 + m1*m6**2*l6**2 + m1**2*m6*l6**2)"
    ),
    # a_{1/6ext y}: fourth display of the arm-force block.
    "a_16ext_y": (
        "(-2*Iz1*m6*l6*n6z + Iz1*m6*l6**2*f6y + c6**2*m6*l6**2*Ix1*f6y"
        " - 2*Iz1*m6*l6*s6*c6*n6x + 2*c6**2*Iz1*m6*l6*n6z"
        " + 2*c6*m6*l6*Ix1*s6*n6x - 2*c6**2*m6*l6*Ix1*n6z"
        " - Iz1*c6**2*m6*l6**2*f6y + 4*Iz1*Ix1*f6y) / (-c6**2*m1*Iz1*m6*l6**2"
        " + m1*c6**2*m6*l6**2*Ix1 + m1*Iz1*m6*l6**2 + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # a_{1/6ext z}: fifth display of the arm-force block.
    "a_16ext_z": (
        "-(-m1*c6*f6z*m6*l6**2 - 2*m6**2*c6*l6*n6y"
        " + 4*Iy6*m6*s6*f6x - 4*Iy6*m1*c6*f6z + 4*Iy6*m1*s6*f6x"
        " - 4*Iy6*m6*c6*f6z - m6**2*c6*f6z*l6**2 + m1*s6*f6x*m6*l6**2"
        " - 2*m1*c6*m6*l6*n6y) / (4*Iy6*m1**2 + 4*Iy6*m6**2"
        " + 8*Iy6*m1*m6 + m1*m6**2*l6**2 + m1**2*m6*l6**2)"
    ),
    # alpha_{1ext x}: first display after "due to the external forces on
    # the base a_{1ext}" (one printed line).
    "alpha_1ext_x": (
        "(4*m6*Iz1*n1x - c6*l6**2*m6*m1*s6*n1z - 2*l6*m6*Iz1*s6*f1y"
        " + 4*m1*Iz1*n1x + c6**2*l6**2*m6*m1*n1x) / (-c6**2*m1*Iz1*m6*l6**2"
        " + m1*c6**2*m6*l6**2*Ix1 + m1*Iz1*m6*l6**2 + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # alpha_{1ext y}: single-line display.
    "alpha_1ext_y": "n1y / Iy1",
    # alpha_{1ext z}: third display of the base-force block.
    "alpha_1ext_z": (
        "(4*Ix1*m6*n1z + 4*m1*Ix1*n1z + m1*m6*l6**2*n1z"
        " - m1*m6*l6**2*(c6)**2*n1z - 2*c6*m6*l6*Ix1*f1y"
        " - m1*m6*l6**2*s6*c6*n1x) / (-c6**2*m1*Iz1*m6*l6**2"
        " + m1*c6**2*m6*l6**2*Ix1 + m1*Iz1*m6*l6**2 + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # a_{1ext x}: printed as two displays, numerator ending "\right) \right/"
    # and the denominator in the next display.
    "a_1ext_x": (
        "-(-m6**2*f1x*l6**2 - c6*m6**2*s6*l6**2*f1z + c6**2*m6**2*f1x*l6**2"
        " - l6**2*m1*m6*f1x - 4*Iy6*f1x*m1 - 4*Iy6*m6*f1x) /"
        " (4*Iy6*m1**2 + 4*Iy6*m6**2 + 8*Iy6*m1*m6 + m1*m6**2*l6**2 + m1**2*m6*l6**2)"
    ),
    # a_{1ext y}: display after a_{1ext x}.
    "a_1ext_y": (
        "-(Iz1*c6**2*m6*l6**2*f1y + 2*c6*m6*l6*Ix1*n1z"
        " - Iz1*m6*l6**2*f1y - c6**2*m6*l6**2*Ix1*f1y + 2*Iz1*m6*l6*s6*n1x"
        " - 4*Iz1*Ix1*f1y) / (-c6**2*m1*Iz1*m6*l6**2 + m1*c6**2*m6*l6**2*Ix1"
        " + m1*Iz1*m6*l6**2 + 4*Iz1*Ix1*m6 + 4*m1*Ix1*Iz1)"
    ),
    # a_{1ext z}: last display of the base-force block.
    "a_1ext_z": (
        "(m1*f1z*m6*l6**2 + (c6)**2*m6**2*l6**2*f1z + 4*Iy6*m6*f1z"
        " + 4*Iy6*f1z*m1 + c6*m6**2*s6*l6**2*f1x) / (4*Iy6*m1**2 + 4*Iy6*m6**2"
        " + 8*Iy6*m1*m6 + m1*m6**2*l6**2 + m1**2*m6*l6**2)"
    ),
    # \ddot q_{6c}: first line of the final display (joint acceleration).
    "qdd_6c": (
        "(4*Iy6*m1*wz*Ix1*wx - 4*Iy6*m1*wx*Iz1*wz - m1*wx*Iz1*wz*m6*l6**2"
        " - m1*m6*l6**2*Iy1*wz*wx + 2*m1*m6*l6**2*Iy1*c1**2*wx*wz"
        " - m1*m6*l6**2*Iy1*s1*wz**2*c1 + m1*wz*Ix1*wx*m6*l6**2"
        " + m1*m6*l6**2*Iy1*c1*wx**2*s1 + 4*m1*tau6*Iy1 + 8*Iy6*tau6*m1 + 2*m1*tau6*m6*l6**2"
        " - 8*Iy6*wx*Iz1*wz*m6 + 16*Iy6*m6*tau6 + 8*Iy6*wz*Ix1*wx*m6"
        " + 8*tau6*Iy1*m6) / ((4*m1*Iy6 + m1*m6*l1**2 + 8*Iy6*m6)*Iy1)"
    ),
    # \ddot q_{6ext}: second line of the final display.
    "qdd_6ext": (
        "(4*n6y*m1 + 4*n6y*m6 + 2*m6*l6*f6z) /"
        " (4*Iy6*m1 + m6*l6**2*m1 + 4*m6*Iy6)"
    ),
    # \ddot q_{6/1ext}: third line of the final display.
    "qdd_61ext": (
        "(-4*m1*Iy6*n1y - 4*Iy6*n1y*m6 - n1y*m6*l6**2*m1"
        " + 2*m6*l6*Iy1*c6*f1z + 2*m6*l6*Iy1*s6*f1x) /"
        " ((4*Iy6*m1 + m6*l6**2*m1 + 4*m6*Iy6)*Iy1)"
    ),
}


def printed_expressions():
    """Parse PRINTED into sympy expressions (dict name -> sympy.Expr)."""
    out = {}
    for name, text in PRINTED.items():
        expr = sympy.sympify(text, locals=SYMBOLS)
        stray = expr.free_symbols - set(SYMBOLS.values())
        if stray:
            raise ValueError(f"{name}: symbols not in SYMBOLS: {stray}")
        out[name] = expr
    return out


# --- spots that look wrong (nothing above is corrected) ----------------------
SUSPICIOUS = [
    # structure
    {"equation": "alpha_1c_x",
     "spot": "... + 4 m1 Iz1 wz Iy6 qd6 \\\\ \\left(-c6^2 m1 Iz1 m6 l6^2 + ... + 4 m1 Ix1 Iz1\\right)",
     "note": "No division sign between numerator and denominator, and the numerator's "
             "opening \\left( is never closed (one \\right) for two \\left(). Chosen "
             "reading: (numerator)/(denominator), i.e. a ')' and '/' inserted, because "
             "the bracket is the same denominator printed for alpha_1c_z (negated), "
             "a_1c_y, alpha_1/6ext, alpha_1ext and a_1ext_y, and only the quotient is "
             "dimensionally an angular acceleration. The literal juxtaposition "
             "(numerator*denominator) is the rejected alternative."},
    {"equation": "a_1c_z",
     "spot": "... + m1^2 m6 l6^2 \\right) \\right) \\right)",
     "note": "Two surplus closing \\right) after the denominator; dropped. Read as "
             "1/2*(numerator)/(denominator)."},
    {"equation": "a_1ext_x",
     "spot": "... - 4 Iy6 m6 f1x \\right) \\right/ $$ $$ \\left( 4 Iy6 m1^2 ...",
     "note": "Numerator and denominator printed in two separate displays, joined by an "
             "unmatched '\\right/'. Read as -(numerator)/(denominator)."},
    {"equation": "a_16ext_x",
     "spot": "\\left( ... \\right. \\\\ ... \\right. \\\\ ... \\right) \\Big/ \\left. \\left( ...",
     "note": "LaTeX delimiters unbalanced (\\right. without \\left), but the visible "
             "parentheses are balanced; read as (numerator)/(denominator)."},
    # symbols that do not belong
    {"equation": "alpha_1c_y", "spot": "+ \\tau_1",
     "note": "tau_1: body 1 is the floating base and has no joint; the arm joint torque "
             "is called tau_6 in qdd_6c. Transcribed as tau1."},
    {"equation": "a_1c_x", "spot": "- 4 l6 s6 tau_1 m6^2 ; - 4 l6 s6 m1 tau_1 m6",
     "note": "tau_1 again (tau_6 expected?). Its coefficient, 2 l6 m6 s6/(4 Iy6 (m1+m6) "
             "+ m1 m6 l6^2), equals that of n6y in a_16ext_x, i.e. it acts as the arm joint "
             "torque. Transcribed as tau1."},
    {"equation": "a_1c_z", "spot": "+ 4 m1 c6 m6 l6 tau_1 ; + 4 m6^2 c6 l6 tau_1",
     "note": "tau_1 again (tau_6 expected?). Coefficient equals that of n6y in "
             "a_16ext_z. Transcribed as tau1."},
    {"equation": "a_1c_z", "spot": "m1 m6^2 l6^3 c6^2 \\omega_1^2 s6",
     "note": "omega_1 without a component (w1). By the x<->z pattern of the other "
             "l6^3 terms, omega_1x^2 is the likely intent (it would combine with "
             "'- s6 m1 m6^2 l6^3 wx^2' into -s6^3 wx^2)."},
    {"equation": "a_1c_z", "spot": "- 4 Iy6 m1 s6 m6 l6 \\dot q_{1z}^2",
     "note": "\\dot q_{1z} is not a coordinate of this model (qd1z). The Iy6*m1*m6*s6*l6 "
             "group has 2*wy*qd6 and wx^2 but lacks the wy^2 and qd6^2 terms that its "
             "Iy6*m6^2 twin has (and that a_1c_x has); this term probably stands for "
             "one of them, and the other seems dropped. (Check: with qd1z^2 -> qd6^2, an "
             "added '- 4 Iy6 m1 s6 m6 l6 wy^2', w1 -> wx, and the two a_1c_x fixes noted "
             "below, a_1c_x and a_1c_z become exact x<->z mirror images, as alpha_1c_x and "
             "alpha_1c_z already are.)"},
    {"equation": "qdd_6c", "spot": "c_1^2, s_1, c_1 (three terms)",
     "note": "c_1, s_1 = cos/sin(q_1) but the base has no joint angle q_1; c_6, s_6 "
             "expected. Transcribed as c1, s1."},
    {"equation": "qdd_6c", "spot": "(4 m1 Iy6 + m1 m6 l_1^2 + 8 Iy6 m6) Iy1",
     "note": "l_1 in the denominator (l_6 expected; l1 transcribed). Also 8 Iy6 m6 where "
             "the same factor is printed 4 Iy6 m1 + m6 l6^2 m1 + 4 m6 Iy6 in qdd_6ext "
             "and qdd_6/1ext (and 4 Iy6 (m1+m6) inside every a_1 denominator)."},
    {"equation": "qdd_6c",
     "spot": "8 Iy6 tau6 m1 ; 16 Iy6 m6 tau6 ; 8 Iy6 wx Iz1 wz m6 ; 8 Iy6 wz Ix1 wx m6 ; "
             "4 m1 tau6 Iy1 vs 8 tau6 Iy1 m6",
     "note": "Odd coefficients: the m6 terms carry twice the coefficient of the matching "
             "m1 terms (4 vs 8 Iy6, 8 vs 16 Iy6 tau6, 4 vs 8 tau6 Iy1), whereas m1 and m6 "
             "appear as (m1+m6) everywhere else. The wx*wz terms are consistent with the "
             "printed denominator (they give (Ix1-Iz1) wx wz / Iy1), so the 8 Iy6 m6 is at "
             "least internally consistent for them; the tau6 coefficients are not "
             "(numerator tau6 part is not 2*denominator + 4(m1+m6) Iy1 or similar)."},
    # duplicated / cancelling terms
    {"equation": "a_1c_x", "spot": "- c6 l6^3 m6^2 m1 \\omega_{1x}^2 (printed twice)",
     "note": "The same term appears twice with the same sign (3rd line and 8th line). "
             "The group lacks a '- c6 l6^3 m6^2 m1 wy^2' that the (wy+qd6)^2 pattern "
             "(- 2 c6 ... wy qd6, - c6 ... qd6^2 are present) requires: one of the two "
             "is probably wy^2."},
    {"equation": "a_1c_x",
     "spot": "+ c6^3 l6^3 m6^2 m1 \\omega_{1x}^2 ... - c6^3 l6^3 m6^2 m1 \\omega_{1x}^2",
     "note": "The two c6^3 wx^2 terms cancel exactly. By comparison with a_1c_z "
             "('- m1 s6 m6^2 l6^3 c6^2 wz^2') the last one is probably '... wz^2'."},
    # cosmetic, for the record
    {"equation": "alpha_1c_z",
     "spot": "\\Big/ \\Big(c6^2 m1 Iz1 m6 l6^2 - m1 c6^2 m6 l6^2 Ix1 - ...)",
     "note": "Not an error: the denominator is printed with the opposite sign of the "
             "one used by alpha_1c_x, a_1c_y, alpha_1/6ext and alpha_1ext."},
]
