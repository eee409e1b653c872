"""Every number of the plant models, in one place, with where it comes from.

Values printed in the papers are cited by section; values the papers do not give are chosen here
and justified in the comment next to them.  SI units throughout (the paper units are converted on
the line that defines the constant).  The robot factories (:func:`plant.bee_plus_plus`,
:func:`plant.robobee`) and the default sensing/disturbance sets read from this module only.

References
----------
* [Bena22] Bena, Yang, Calderon, Perez-Arancibia, IEEE T-RO 2022.
* [Chir14] Chirarattananon, Ma, Wood, IEEE ICRA 2014.
* [Ma13] Ma, Chirarattananon, Fuller, Wood, "Controlled flight of a biologically inspired,
  insect-scale robot", Science 340, 2013 (supplementary: RoboBee inertia).
* [Full14] Fuller, Helbling, Chirarattananon, Wood, "Using a MEMS gyroscope to stabilize the
  attitude of a fly-sized hovering robot", IMAV 2014 / J. R. Soc. Interface 2014
  (flapping-wing stroke-averaged drag coefficient b_w ~ 2e-4 N s/m).
"""

from __future__ import annotations

import math

# ---------------------------------------------------------------------------------------------
# Bee++ (Bena et al. 2022)
# ---------------------------------------------------------------------------------------------
#: Mass without markers [Bena22, Sec. II-A]: 95 mg.
BEE_MASS = 95e-6
#: Yaw inertia [Bena22, Sec. IV-D]: "estimated to be 4e-9 kg m^2".
BEE_JZZ = 4.0e-9
#: Roll/pitch inertia: not in the paper.  Lumped-mass estimate: the four actuators (about half of
#: the 95 mg) hang below the wing plane over ~15 mm (m L^2/12 ~ 0.9e-9), the airframe top, wings and
#: transmissions (~25 mg) sit ~8 mm above the centre of mass (~1.6e-9): J_xx ~ J_yy ~ 2.5e-9,
#: i.e. 0.6 J_zz (J_zz is larger because the four wings spread the mass in the b1-b2 plane).
#: The body is symmetric about the b1-b3 and b2-b3 planes [Bena22, Sec. II-A], so J is diagonal.
BEE_JXX = 2.5e-9
BEE_JYY = 2.5e-9
#: Inclined-stroke-plane angle beta [Bena22, Sec. II-B]: 5 deg.
BEE_BETA = math.radians(5.0)
#: Yaw lever arm d3 [Bena22, Sec. II-B]: 9.3 mm.  The roll and pitch lever arms d1, d2 of eq. (10)
#: are not printed; the four force centres sit symmetrically about both body planes, and we place
#: them at (+-d2, +-d1, 0) with d1 = d2 = d3 (a b1-directed in-plane force at lateral offset d1 has
#: yaw lever arm d1, so d3 = d1 makes the lever-arm model and a point-force model the same).
BEE_D1 = 9.3e-3
BEE_D2 = 9.3e-3
BEE_D3 = 9.3e-3
#: Per-wing force limit (magnitude, normal to the stroke plane) at the largest stroke, 75 deg at
#: 150 Hz [Bena22, Fig. 5 caption]: "in the order of 2.8 mN (0.7 mN for a single wing)".  0.7 mN
#: reproduces the paper's maximum yaw torque 2 * 0.7e-3 * 9.3e-3 * sin(5 deg) = 1.13e-6 N m
#: (Sec. IV-D: 5.7e-7 is "50.44 %" of the maximum, i.e. 1.13e-6).
BEE_WING_FORCE_MAX = 0.7e-3
#: Flapping frequency nu and the largest wingstroke angle (peak to peak) [Bena22, Sec. II-B, IV-B].
BEE_FLAP_FREQUENCY = 150.0
BEE_STROKE_MAX = math.radians(75.0)
#: Trim offsets of the Bee++ (``BeePlusPlus.torque_offset``, ``.misalignment``; zero by default,
#: so the calibrated rows keep their meaning).  Bena et al. print none; Chirarattananon et al.
#: identify such offsets on every RoboBee and say they "vary considerably from robot to robot as a
#: result of manufacturing imperfections" [Chir14, Sec. V-A].  Ranges from the assembly
#: tolerances (stated, not fitted; ``experiments.papers.hypotheses`` flies their ends):
#:
#: * roll/pitch: the centre of mass 0.1-0.3 mm off the thrust line (as for the RoboBee below),
#:   ``e m g`` = 0.9-2.8e-7 N m; a 5 % force mismatch of one wing gives the same order
#:   (0.05 F_hover d1 = 1.1e-7 N m, F_hover = m g / (4 cos beta) = 0.23 mN);
#: * yaw: a stroke plane inclined by beta + 0.5 deg on one wing to beta + 1 deg on all four in the
#:   yaw-adding sense (the 5-deg inclination is set by hand at assembly), ``F_hover d3 cos(beta)
#:   d(beta)`` per wing = 1.9e-8 to 1.5e-7 N m;
#: * thrust misalignment: a 0.5-2 deg tilt of the mean stroke plane, 0.01-0.035 rad (the RoboBee's
#:   1-2 deg, below).
BEE_TORQUE_OFFSET_RANGE = ((0.9e-7, 2.8e-7), (0.9e-7, 2.8e-7), (1.9e-8, 1.5e-7))
#: The thrust misalignment range of :data:`BEE_TORQUE_OFFSET_RANGE`'s last item (rad, about the
#: body x and y axes): a 0.5-2 deg tilt of the Bee++'s mean stroke plane.
BEE_MISALIGNMENT_RANGE = ((0.01, 0.035), (0.01, 0.035))
#: Bena et al. run the controller at 2 kHz [Bena22, Sec. IV-A].
BEE_CONTROLLER_RATE = 2000.0
#: Loop latency of the Bee++ set-up: not in the paper.  Vicon Tracker's processing latency is
#: 3-5 ms for a few markers and the data go through one relay computer (Target Computer 2) to
#: the 2-kHz target [Bena22, Sec. IV-A]; we take 6 ms (3 motion-capture samples), half the 12 ms
#: measured for the RoboBee's xPC chain, which has more stages [Chir14, Sec. V-A].
BEE_LATENCY = 6e-3

# ---------------------------------------------------------------------------------------------
# RoboBee (Chirarattananon et al. 2014)
# ---------------------------------------------------------------------------------------------
#: Mass [Chir14, Sec. II-A]: 80 mg.
ROBOBEE_MASS = 80e-6
#: Inertia (diagonal, [Chir14, Sec. II-B]): not printed there; values of the same 80-mg design
#: from [Ma13, supplementary] (J_x 1.42e-9, J_y 1.34e-9, J_z 0.45e-9 kg m^2).  The same
#: diag(1.42, 1.34, 0.45)e-9 kg m^2 is what public RoboBee simulations carry (a fork of Drake's
#: examples); we have not verified it against Ma et al. 2013 itself (not in the seeds).
ROBOBEE_JXX = 1.42e-9
ROBOBEE_JYY = 1.34e-9
ROBOBEE_JZZ = 0.45e-9
#: Thrust lag coefficient gamma of Gamma' = gamma (T - Gamma) [Chir14, Sec. III-A]: value not
#: printed.  The actuator-transmission-wing system is a resonator at ~120 Hz [Chir14, Sec. II-A]
#: with quality factor ~3-4, whose amplitude envelope settles with time constant 2Q/omega_n ~ 10 ms:
#: gamma = 100 1/s (a 16-Hz first-order lag; faster than the 10-30 rad/s attitude loop).
ROBOBEE_THRUST_LAG = 100.0
#: Thrust limit: the 80-mg RoboBee lifts about 1.3-1.5 times its weight [Ma13]; we use 1.4 m g.
ROBOBEE_THRUST_TO_WEIGHT = 1.4
#: Torque limits (magnitude per axis, N m).  Roll/pitch from asymmetric stroke amplitude and
#: offset are of order 1 uN m for this design [Ma13]; yaw from split cycle is weaker (we take half).
ROBOBEE_TORQUE_MAX = (1.0e-6, 1.0e-6, 0.5e-6)
#: True unknown parameters of [Chir14, Sec. III-C] (torque offsets tau_o, thrust misalignment
#: eps_x, eps_y, normalized thrust offset T_o).  Realistic non-zero values: manufacturing leaves
#: the thrust line ~0.2 mm off the centre of mass (0.2e-3 * m g ~ 1.6e-7 N m); a 1-2 deg tilt of the
#: mean stroke plane (0.02-0.035 rad); and a 5 % thrust offset (0.5 m/s^2 in Gamma units).
ROBOBEE_TORQUE_OFFSET = (1.5e-7, -1.0e-7, 3.0e-8)
ROBOBEE_MISALIGNMENT = (0.03, -0.02)
ROBOBEE_THRUST_OFFSET = 0.5
#: Controller at 10 kHz, motion capture at 500 Hz, 12 ms loop latency [Chir14, Sec. V-A].
ROBOBEE_CONTROLLER_RATE = 10000.0
ROBOBEE_LATENCY = 12e-3

# ---------------------------------------------------------------------------------------------
# Motion capture (both set-ups: Vicon at 500 Hz [Bena22, Sec. IV-A], [Chir14, Sec. V-A])
# ---------------------------------------------------------------------------------------------
MOCAP_RATE = 500.0
#: Position noise (standard deviation per axis).  Not in the papers: Vicon jitter for a static
#: marker set in a small (0.3 m)^3 volume is a few hundredths of a millimetre; 0.05 mm here.
MOCAP_POSITION_NOISE = 5e-5
#: Attitude noise (standard deviation of a small rotation about each body axis): 0.05 mm marker
#: jitter over a ~30 mm marker baseline gives ~1.7e-3 rad; we use 1e-3 rad (0.06 deg) since the
#: pose fit averages several markers.
MOCAP_ATTITUDE_NOISE = 1e-3
#: Cut-off frequencies of the first-order low-pass filters applied to the finite differences
#: (the papers say "filtered derivatives" [Chir14, Sec. V-A] without constants).  40 Hz for
#: velocity and angular velocity keeps their lag (~4 ms) below the loop latency while cutting the
#: differentiated noise by ~3x; the acceleration (a second difference) uses 15 Hz.
VELOCITY_CUTOFF = 40.0
ANGULAR_VELOCITY_CUTOFF = 40.0
ACCELERATION_CUTOFF = 15.0

# ---------------------------------------------------------------------------------------------
# Disturbances (all off by default except the Bee++'s physical ISP force)
# ---------------------------------------------------------------------------------------------
#: Stroke-averaged body drag of a flapping-wing robot, linear in airspeed [Full14]: 2e-4 N s/m.
FLAPPING_DRAG = 2e-4
#: Correlation time of the random (tether, airflow) torque: a first-order Gauss-Markov process
#: with 0.2 s correlation gives the slow drifts of Bena et al. Fig. 6 (yaw wander over seconds).
RANDOM_TORQUE_CORRELATION_TIME = 0.2
#: The flight arena's random torque (``Robot.arena``), roll/pitch/yaw standard deviations (N m):
#: a stand-in for the tether and airflow that both papers blame for their errors (Bena et al.
#: 2022, Sec. IV-C: "yaw-torque disturbances exerted by the surrounding airflow and electrical
#: tether"; Chirarattananon et al. 2014, Sec. V: the tether's "unpredictable nature").  Neither
#: paper gives a magnitude, so each robot's is sized ONCE from one experiment and held fixed for
#: every other scenario and the comparison (those are predictions, not fits).
#:
#: Bee++: roll/pitch 3.0e-7 N m, chosen so that the 20-s hover of Sec. IV-C has RMS roll/pitch
#: near the paper's 7.0/4.2 deg (we get ~7.0/7.0 deg: the model is symmetric, the prototype is
#: not); 3.5 % of the roll torque available at hover.  Yaw 1.65e-7 N m, 22 % of the yaw torque
#: available at hover: it gave the paper's 9.6 deg of hover yaw error with the first, 14-rad/s yaw
#: loop; the stiffer yaw loop the controller now uses (``controllers.cascaded.gains``) holds it to
#: ~5 deg, and matching 9.6 deg again would take ~60 % of the yaw authority as random torque,
#: which we do not consider plausible, so we keep 1.65e-7 and report the difference.
BEE_ARENA_TORQUE_STD = (3.0e-7, 3.0e-7, 1.65e-7)
#: RoboBee: roll/pitch 1.0e-7 N m, yaw 5.0e-8 N m, chosen so that the hover of Table I row 1
#: (after the trimming flight, :func:`experiments.papers.chirarattananon.trimmed_controller`) has a
#: lateral RMS near its 0.72/0.70 cm (we get 0.73/0.69 cm).  That is 10 % of the roll torque limit.
ROBOBEE_ARENA_TORQUE_STD = (1.0e-7, 1.0e-7, 5.0e-8)
#: Random vertical force (``Disturbances.random_vertical_force_std``, N; same process and
#: correlation time), sized the same way on one altitude row per robot: Bee++ 1.2e-4 N (13 % of
#: its weight) for the 1.1 cm of the Sec. IV-C hover (we get ~1.1 cm), RoboBee 1.6e-5 N (2 % of
#: its weight) for the 0.15 cm of Table I row 1 (~0.15 cm).  The reproduce rows used for sizing
#: carry ``"calibrated": true`` (``experiments.papers.paper_values.CALIBRATED``).
BEE_ARENA_VERTICAL_FORCE_STD = 1.2e-4
ROBOBEE_ARENA_VERTICAL_FORCE_STD = 1.6e-5

# ---------------------------------------------------------------------------------------------
# Arena (crash detection)
# ---------------------------------------------------------------------------------------------
#: Default arena: a 1 m box, x and y in [-0.5, 0.5] m, z in [0, 1] m (the floor is z = 0).
ARENA_LOW = (-0.5, -0.5, 0.0)
ARENA_HIGH = (0.5, 0.5, 1.0)
