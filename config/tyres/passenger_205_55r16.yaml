# Magic Formula 5.2 pure-lateral coefficients of one passenger-car tyre (eps_sim/magic_formula/1).
#
# FORMAT. A YAML mirror of the .tir property file: the sections below carry the .tir names of
# [DIMENSION], [VERTICAL], [SCALING_COEFFICIENTS], [LATERAL_COEFFICIENTS] and
# [ALIGNING_COEFFICIENTS] that MF 5.2 pure side slip uses (F_y0, M_z0; Pacejka 2002, §4.3.2).
# Each entry is a bare number or {value, unit, source, note}; units: FNOMIN in N,
# UNLOADED_RADIUS in m, everything else "1". Signs are the file's ISO / TYDEX tyre signs
# (positive slip angle -> negative F_y, so PKY1 < 0 and PDY1 > 0; positive inclination = top to
# the right); eps_sim/models/tyres/magic_formula.py maps them onto eps_sim's. Every lateral and
# aligning coefficient is required (QBZ4, QBZ5 default 0); scaling factors default to 1. The
# loader refuses missing, unknown, non-numeric, non-finite and impossible values.
#
# SOURCE. H. B. Pacejka, "Tyre and Vehicle Dynamics", 2nd ed. (2006), Appendix 3, Table A3.1:
# the book's worked-example passenger-car tyre 205/60R15 91V at 2.2 bar, F_z0 = 4000 N,
# R0 = 0.313 m. The name of this file is the project's default passenger-tyre slot; no
# published 205/55R16 MF set was at hand, and the 205/60R15 is the closest standard set.
# The book writes its set in MF-2006 form (PKY4 = 2, PKY5 = 0); at zero camber that form
# reduces to the MF 5.2 equations used here, apart from MF-2006's alpha* = tan(alpha). Re-expression (each marked with a `note` below):
#  * PDY1, PDY2: the book prints -0.990 and +0.145 (its table carries the ISO sign in D_y:
#    mu_y = -0.990 + 0.145 df_z, a friction that falls with load). The MF 5.2 .tir habit is
#    mu_y > 0 with the sign in PKY1 alone. Because sin(C atan(.)) is odd, D_y -> -D_y with
#    B_y = K_y/(C_y D_y) -> -B_y leaves F_y0 unchanged at every slip angle and load; B_y enters
#    M_z0 only through QBZ10 = 0. So mu_y = 0.990 - 0.145 df_z here is exact: both negated
#    (until 2026-12-23 PDY2 kept the book's sign, which made the friction rise with load). A .tir
#    written as the book prints it reads the same (magic_formula.py, MagicFormulaLateral).
#  * PHY3: MF-2006 has no PHY3; its camber thrust comes from K_ygamma0 = F_z (PKY6 + PKY7 dfz)
#    with PKY6 = -0.92, PKY7 = -0.24. PHY3 = F_z0 (PKY6 - PVY3) / K_y(F_z0) = 0.0337 reproduces
#    the book's camber stiffness -3680 N/rad per tyre at the nominal load (approximate off it).
#  * QDZ3, QBZ5, PKY3 multiply |gamma*| (with gamma* = sin gamma) in the 2006 book, gamma or
#    |gamma| in MF 5.2; the values are kept (QDZ3 = 0.007 is tiny). QBZ4 = 0 (not in the book).
#  * Scaling factors are not tabulated: all 1.
format: eps_sim/magic_formula/1
name: pacejka2006_205_60r15
source: "Pacejka, Tyre and Vehicle Dynamics, 2nd ed. (2006), App. 3, Table A3.1 (205/60R15 91V, 2.2 bar)"

dimension:
  UNLOADED_RADIUS: {value: 0.313, unit: m, source: "Table A3.1, R0"}

vertical:
  FNOMIN: {value: 4000.0, unit: N, source: "Table A3.1, F_z0"}

scaling:
  LFZO: 1.0
  LMUY: 1.0
  LKY: 1.0
  LCY: 1.0
  LEY: 1.0
  LHY: 1.0
  LVY: 1.0
  LGAY: 1.0
  LTR: 1.0
  LRES: 1.0
  LGAZ: 1.0

lateral:                 # Table A3.1, lateral force pure side slip
  PCY1: 1.193
  PDY1: {value: 0.990, unit: "1", source: "Table A3.1 prints -0.990",
         note: "sign moved into B_y (PKY1 < 0), exact re-expression, see header"}
  PDY2: {value: -0.145, unit: "1", source: "Table A3.1 prints 0.145",
         note: "negated with PDY1 (D_y -> -D_y as a whole), exact re-expression, see header"}
  PDY3: -11.23
  PEY1: -1.003
  PEY2: -0.537
  PEY3: -0.083
  PEY4: -4.787
  PKY1: -14.95
  PKY2: 2.130
  PKY3: -0.028
  PHY1: 0.003
  PHY2: -0.001
  PHY3: {value: 0.0337, unit: "1", source: "derived: F_z0 (PKY6 - PVY3) / K_y(F_z0), PKY6 = -0.92",
         note: "MF-2006 camber stiffness K_ygamma0 expressed as the MF 5.2 camber shift; see header"}
  PVY1: 0.045
  PVY2: -0.024
  PVY3: -0.532
  PVY4: 0.039

aligning:                # Table A3.1, aligning moment pure side slip
  QBZ1: 8.964
  QBZ2: -1.106
  QBZ3: -0.842
  QBZ4: {value: 0.0, unit: "1", source: "not in Table A3.1 (MF-2006 has no gamma-linear B_t term)"}
  QBZ5: -0.227
  QBZ9: 18.47
  QBZ10: 0.0
  QCZ1: 1.180
  QDZ1: 0.100
  QDZ2: -0.001
  QDZ3: 0.007
  QDZ4: 13.05
  QDZ6: -0.008
  QDZ7: 0.000
  QDZ8: -0.296
  QDZ9: -0.009
  QEZ1: -1.609
  QEZ2: -0.359
  QEZ3: 0.0
  QEZ4: 0.174
  QEZ5: -0.896
  QHZ1: 0.007
  QHZ2: -0.002
  QHZ3: 0.147
  QHZ4: 0.004
