"""Train car body on an irregular track: passenger coach and freight wagon (pure core).

Reduced linear multibody models (small motions about static equilibrium, REP 103 axes:
x along the track in the running direction, y left, z up), assembled by
:mod:`admt_ros.models.train_mbs` and stepped by exact discretisation. See docs/train.md
for the model, the reading of the garbled Tables 3-4 and the source of every default.

* passenger: car body (y, z, roll, pitch, yaw), two bogie frames (y, z, roll, pitch,
  yaw), four wheelsets (y, z, roll); primary (per axle box) and secondary (per air
  spring) springs and dampers; each wheel sits on the rail through the track stiffness
  and damping of Table 3 (vertical at each rail, lateral at each rail); 27 DOF.
* freight: car body (y, z, roll, pitch, yaw), two bolsters (y, z, roll), four side
  frames (y, z, pitch), four wheelsets (y, z, roll): three-piece 18-100 bogies with
  spring sets and friction wedges between bolster and side frames (smoothed Coulomb in the
  track-following model; stick-slip elements, a stiffness in series with a Coulomb slider,
  for wedges, centre plate and side bearers in the creep model), stiff axle-box contacts
  (Table 4), centre plate/side bearings; 35 DOF (creep: 49 and the sliders' states).

Excitation: the FRA irregularity (vertical profile, alignment, cross-level) sampled at
each wheelset, wheelset i at track position s_i(t) = v t - (x_front - x_i), i.e. with
the delays the wheelbase and bogie spacing give at speed v. Outputs: accelerations of
the car-body floor over the front bogie, at the centre and over the rear bogie
(``imu_front``, ``imu_centre``, ``imu_rear``; kind 'imu', m/s^2).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.interfaces import MarkerSpec, ModelError, Output, PlantModel
from ..core.memo import LRU, freeze
from ..core.params import Param, ParameterError
from . import track as trk
from . import wheelrail as wrl
from .train_mbs import LinearMBS, StateSpace, WheelRailContact, advance, excite_one, run_block

G = 9.81
VEHICLES = ('passenger', 'freight')
WHEELSET_MODELS = ('track_following', 'creep')
#: track-rate step for the instantaneous wheel-load outputs (central difference) [s]
RATE_H = 1e-4
MAX_DT = 0.005          # IMU outputs at >= 200 Hz
#: Y/Q evaluation distance of the derailment flag (EN 14363 / UIC 518: 2 m) [m]
DERAILMENT_WINDOW_M = 2.0
#: generated track realisations per process (shared, read-only; core.memo)
_TRACKS = LRU('train_track', 8)


def _frozen(track):
    freeze(track.vertical, track.alignment, track.crosslevel)
    return track

# -- parameters -----------------------------------------------------------------------
# Defaults: Table 3 / Table 4 of the paper where given (corrected readings in docs/train.md),
# otherwise the literature source named in the description (and in config/train.yaml).


def _p(name, default, desc, units='', **kw):
    t = 'float_array' if isinstance(default, (list, tuple)) else 'float'
    kw.setdefault('min', 0.0)
    return Param(name, default, desc, units, type=t, **kw)


PASSENGER = (
    _p('passenger.carbody_mass', 33250.0, 'car body mass (Table 3)', 'kg', exclusive_min=True),
    _p('passenger.carbody_inertia', [56.8e3, 1970e3, 1970e3], 'car body Ixx, Iyy, Izz (Manchester benchmark vehicle 1, Iwnicki 1999)', 'kg m^2', length=3, exclusive_min=True),
    _p('passenger.bogie_mass', 2296.3, 'bogie frame mass (Table 3 prints 22963: decimal point lost)', 'kg', exclusive_min=True),
    _p('passenger.bogie_inertia', [1722.0, 1476.0, 3067.0], 'bogie frame Ixx, Iyy, Izz (Manchester benchmark vehicle 1)', 'kg m^2', length=3, exclusive_min=True),
    _p('passenger.wheelset_mass', 2150.0, 'wheelset mass (Table 3)', 'kg', exclusive_min=True),
    _p('passenger.wheelset_roll_inertia', 1120.0, 'wheelset roll inertia Ixx (Manchester benchmark vehicle 1)', 'kg m^2', exclusive_min=True),
    _p('passenger.wheel_radius', 0.46, 'wheel radius (Table 3)', 'm', exclusive_min=True),
    _p('passenger.primary_stiffness', [4.08e7, 4.56e6, 1.40e6], 'primary kx, ky, kz per axle box (Table 3)', 'N/m', length=3),
    _p('passenger.primary_damping', [0.0, 0.0, 4.0e3], 'primary cx, cy, cz per axle box (Manchester benchmark vehicle 1: 4 kN s/m vertical)', 'N s/m', length=3),
    _p('passenger.secondary_stiffness', [3.5e5, 3.5e5, 4.275e5], 'secondary kx, ky, kz per air spring (Table 3; kz = 1.71e6/4: Table 3 gives the total of the four springs)', 'N/m', length=3),
    _p('passenger.secondary_damping', [0.0, 1.6e4, 2.0e4], 'secondary cx, cy, cz per air spring position (cy: one 32 kN s/m lateral damper per bogie split over 2 positions; cz 20 kN s/m; typical coach values, Iwnicki 2006 handbook)', 'N s/m', length=3),
    _p('passenger.track_stiffness', [18e6, 44e6], 'track lateral, vertical stiffness under each wheel (Table 3)', 'N/m', length=2, exclusive_min=True),
    _p('passenger.track_damping', [1e5, 4e5], 'track lateral, vertical damping under each wheel (Table 3)', 'N s/m', length=2),
    _p('passenger.bogie_semi_spacing', 9.5, 'half the distance between bogie centres (Manchester benchmark vehicle 1)', 'm', exclusive_min=True),
    _p('passenger.semi_wheelbase', 1.28, 'half the bogie wheelbase (Manchester benchmark vehicle 1)', 'm', exclusive_min=True),
    _p('passenger.contact_semi_spacing', 0.75, 'half the lateral distance of the wheel-rail contacts (standard gauge)', 'm', exclusive_min=True),
    _p('passenger.primary_semi_spacing', 1.0, 'half the lateral distance of the axle-box springs', 'm', exclusive_min=True),
    _p('passenger.secondary_semi_spacing', 1.0, 'half the lateral distance of the air springs', 'm', exclusive_min=True),
    _p('passenger.carbody_cg_height', 1.8, 'car body CoG above the rail head', 'm', exclusive_min=True),
    _p('passenger.bogie_cg_height', 0.6, 'bogie frame CoG above the rail head', 'm', exclusive_min=True),
    _p('passenger.secondary_height', 0.9, 'air spring (secondary) height above the rail head', 'm', exclusive_min=True),
    _p('passenger.floor_height', 1.2, 'car body floor (IMU) above the rail head', 'm', exclusive_min=True),
    # wheelset_model: creep
    _p('passenger.wheelset_yaw_inertia', 1120.0, 'wheelset yaw inertia Izz (creep model; Manchester benchmark vehicle 1)', 'kg m^2', exclusive_min=True),
    _p('passenger.conicity', 0.15, 'equivalent conicity lambda (creep model: rolling radii r0 +- lambda y up to the flange; new S1002/UIC60-like, estimate)', '', exclusive_min=True, max=1.0),
    _p('passenger.flange_clearance', 0.007, 'lateral play of the wheelset to flange contact (creep model; estimate for 1435 mm gauge)', 'm', exclusive_min=True),
)

FREIGHT = (
    _p('freight.carbody_mass', 90000.0, 'car body mass, loaded (Table 4)', 'kg', exclusive_min=True),
    _p('freight.carbody_inertia', [1.19e5, 1.25e6, 1.28e6], 'car body Ixx, Iyy, Izz: uniform box 12.7 x 3.1 x 2.5 m of 90 t (estimate, no source)', 'kg m^2', length=3, exclusive_min=True),
    _p('freight.bolster_mass', 596.2, 'bolster mass (Table 4)', 'kg', exclusive_min=True),
    _p('freight.bolster_roll_inertia', 310.0, 'bolster roll inertia: slender bar of 2.5 m (estimate)', 'kg m^2', exclusive_min=True),
    _p('freight.sideframe_mass', 526.3, 'side frame mass with springs (Table 4)', 'kg', exclusive_min=True),
    _p('freight.sideframe_pitch_inertia', 253.0, 'side frame pitch (and, creep model, yaw) inertia: slender bar of 2.4 m (estimate)', 'kg m^2', exclusive_min=True),
    _p('freight.wedge_mass', 21.6, 'friction wedge mass (Table 4; wedge inertia ignored as in the paper, mass lumped into the bolster)', 'kg'),
    _p('freight.wheelset_mass', 1250.0, 'wheelset mass (RU1-950 wheelset, Orlova & Boronenko 2006)', 'kg', exclusive_min=True),
    _p('freight.wheelset_roll_inertia', 700.0, 'wheelset roll inertia (m r_g^2, r_g = 0.75 m; estimate)', 'kg m^2', exclusive_min=True),
    _p('freight.wheel_radius', 0.475, 'wheel radius (Table 4)', 'm', exclusive_min=True),
    _p('freight.spring_stiffness', [6.43e5, 6.32e5], 'lateral, vertical stiffness of one (double) spring (Table 4)', 'N/m', length=2),
    Param('freight.springs_per_set', 7, 'double springs per spring set (18-100 bogie: 7)', '', type='int', min=1),
    Param('freight.wedge_springs_per_set', 2, 'double springs of a set that carry the two wedges (18-100: 2)', '', type='int', min=0),
    _p('freight.wedge_mu', 0.3, 'wedge friction coefficient (Table 4)', ''),
    _p('freight.wedge_angle', 45.0, 'wedge angle from the vertical (18-100: 45 deg)', 'deg', exclusive_min=True, max=89.0),
    _p('freight.wedge_lateral_factor', 1.0, 'lateral wedge friction force as a fraction of the vertical one (assumption)', ''),
    _p('freight.friction_velocity', 0.01, 'smoothing velocity v_eps of the Coulomb law F0 tanh(v/v_eps)', 'm/s', exclusive_min=True),
    _p('freight.axlebox_stiffness', 1e8, 'axle-box contact stiffness, vertical and lateral (Table 4)', 'N/m', exclusive_min=True),
    _p('freight.axlebox_damping', 3e4, 'axle-box contact damping (Table 4)', 'N s/m'),
    _p('freight.centre_plate_stiffness', 1e8, 'centre plate / side bearing contact stiffness (taken = axle-box contact, Table 4)', 'N/m', exclusive_min=True),
    _p('freight.centre_plate_damping', 3e4, 'centre plate contact damping (taken = axle-box contact)', 'N s/m'),
    _p('freight.track_stiffness', [18e6, 44e6], 'track lateral, vertical stiffness under each wheel (Table 3; Table 4 gives none)', 'N/m', length=2, exclusive_min=True),
    _p('freight.track_damping', [1e5, 4e5], 'track lateral, vertical damping under each wheel (Table 3)', 'N s/m', length=2),
    _p('freight.bogie_semi_spacing', 4.325, 'half the bogie centre distance (4-axle gondola 12-132: 8.65 m)', 'm', exclusive_min=True),
    _p('freight.semi_wheelbase', 0.925, 'half the 18-100 wheelbase of 1.85 m', 'm', exclusive_min=True),
    _p('freight.contact_semi_spacing', 0.75, 'half the lateral distance of the wheel-rail contacts', 'm', exclusive_min=True),
    _p('freight.spring_set_semi_spacing', 1.018, 'half the lateral distance of the spring sets / side frames (18-100: 2.036 m)', 'm', exclusive_min=True),
    _p('freight.side_bearing_semi_spacing', 0.762, 'half the side-bearing spacing (body roll support on the bolster)', 'm', exclusive_min=True),
    _p('freight.carbody_cg_height', 2.0, 'loaded car body CoG above the rail head (estimate)', 'm', exclusive_min=True),
    _p('freight.centre_plate_height', 0.8, 'centre plate height above the rail head', 'm', exclusive_min=True),
    _p('freight.bolster_cg_height', 0.65, 'bolster CoG height', 'm', exclusive_min=True),
    _p('freight.spring_set_height', 0.5, 'spring set / wedge height', 'm', exclusive_min=True),
    _p('freight.sideframe_cg_height', 0.48, 'side frame CoG height', 'm', exclusive_min=True),
    _p('freight.floor_height', 1.3, 'wagon floor (IMU) above the rail head', 'm', exclusive_min=True),
    # wheelset_model: creep
    _p('freight.wheelset_yaw_inertia', 700.0, 'wheelset yaw inertia Izz (creep model; m r_g^2, estimate)', 'kg m^2', exclusive_min=True),
    _p('freight.conicity', 0.2, 'equivalent conicity lambda (creep model: rolling radii r0 +- lambda y up to the flange; 0.2: a worn freight wheel, estimate)', '', exclusive_min=True, max=1.0),
    _p('freight.flange_clearance', 0.009, 'lateral play of the wheelset to flange contact (creep model; estimate)', 'm', exclusive_min=True),
    _p('freight.bolster_yaw_inertia', 310.0, 'bolster yaw inertia (creep model; slender bar of 2.5 m, estimate)', 'kg m^2', exclusive_min=True),
    _p('freight.wedge_semi_spacing', 0.2, 'half the longitudinal distance of the two wedges of a spring set (creep model; estimate)', 'm', exclusive_min=True),
    _p('freight.centre_plate_friction_torque', 13.2e3, 'centre-plate friction torque against bogie yaw (creep model; 0.3 x half the body weight x 2/3 of a 0.15 m plate radius, estimate)', 'N m'),
    _p('freight.wedge_stick_stiffness', 1e8, 'stiffness of a stuck wedge contact in each direction (creep model: in series with the Coulomb slider; reading: the Table 4 steel-on-steel contact stiffness, no published wedge value found, docs/train.md 9.6)', 'N/m', exclusive_min=True),
    _p('freight.centre_plate_stick_stiffness', 2e6, 'yaw stiffness of the stuck centre plate (creep model: in series with its friction torque; reading: 1e8 N/m at +-0.1 m, no source)', 'N m/rad', exclusive_min=True),
    _p('freight.side_bearer_preload', 0.0, 'vertical preload of each side bearer (creep model; 18-100: side bearers with clearance, none in straight running)', 'N'),
    _p('freight.side_bearer_friction', 0.3, 'friction coefficient of the side bearers (creep model; estimate)', ''),
)

COMMON = (
    Param('vehicle', 'passenger', 'vehicle model', '', type='str', choices=VEHICLES),
    Param('speed', 50.0, 'running speed v', 'm/s', min=0.0, exclusive_min=True, max=150.0),
    Param('track_class', 5, 'US FRA track class of Table 5 (1 worst ... 6 best)', '', type='int', choices=(1, 2, 3, 4, 5, 6)),
    Param('wavelength_band', [1.524, 304.8], 'irregularity wavelength band [min, max] (FRA limits)', 'm', type='float_array', length=2, min=0.0, exclusive_min=True),
    Param('psd_k', 0.25, 'factor k of the FRA PSD form (0.25 in the vehicle-track literature)', '', min=0.0, exclusive_min=True),
    Param('irregularities', ['vertical', 'alignment', 'crosslevel'], 'irregularity channels applied', '', type='str_array'),
    Param('track_seed', 0, 'random seed of the irregularity phases', '', type='int', min=0),
    Param('track_length', 20000.0, 'length of the generated (periodic) track', 'm', exclusive_min=True, min=0.0),
    Param('track_ds', 0.0, 'track grid step (0: min(0.25 m, shortest wavelength / 8))', 'm'),
    Param('lead_in', 50.0, 'irregularity faded in over the first metres (start in equilibrium)', 'm'),
    Param('profile_csv', '', 'measured profile CSV (s, vertical, alignment, crosslevel in m); empty: FRA', '', type='str'),
    Param('imu_gravity', False, 'add gravity as an accelerometer senses it (REP 145 specific force)', '', type='bool'),
    Param('marker_exaggeration', 10.0, 'factor on the suspension deflections (y, z, roll, pitch, yaw) in the markers', '',
          min=1.0),
    Param('wheelset_model', 'track_following', 'wheelsets follow the rails through the track lateral stiffness (track_following) '
          'or have yaw freedom and run on Kalker creep forces, conicity and flange contact (creep)', '',
          type='str', choices=WHEELSET_MODELS),
    Param('creep_law', 'shen_hedrick_elkins', 'creep model: saturation law of the creep forces (or linear Kalker)', '',
          type='str', choices=tuple(wrl.CREEP_LAWS)),
    Param('wheel_rail_friction', 0.3, 'wheel-rail friction coefficient mu (creep saturation and Nadal limit)', '', min=0.0, exclusive_min=True),
    Param('creep_factor', 1.0, 'factor on Kalker\'s creep coefficients (1: the theory; measured ones are often 0.5-0.8 of it)', '', min=0.0, exclusive_min=True),
    Param('rail_head_radius', 0.3, 'transverse radius of the rail head for the Hertz ellipse (UIC60: 0.3 m)', 'm', min=0.0, exclusive_min=True),
    Param('tread_contact_angle', 0.025, 'contact angle delta0 of the centred wheelset (creep model; rail inclination 1:40): the contact-angle function is delta0 +- epsilon y / b', 'rad', min=0.0, max=0.5),
    Param('contact_angle_parameter', 0.0, "Wickens' contact-angle parameter epsilon of the equivalent profile: delta_left - delta_right = 2 epsilon y / b, gravitational stiffness W epsilon / b (creep model; 0: epsilon = the conicity, the value of coned wheels on knife-edge rails)", '', min=0.0, max=50.0),
    Param('flange_height', 0.028, 'flange height above the tread: with the flange angle it sets the derailment bound of the flange penetration, h / tan(flange_angle) (creep model; 28 mm, S1002 / GOST wheels)', 'm', min=0.0, exclusive_min=True),
    Param('flange_angle', 70.0, 'flange contact angle for the Nadal limit', 'deg', min=0.0, exclusive_min=True, max=89.0),
)


class TrainPlant(PlantModel):
    """Passenger coach or freight wagon on an FRA-class irregular track."""

    kind = 'train'
    PARAMS = COMMON + PASSENGER + FREIGHT
    MASS_PARAMS = ('passenger.carbody_mass', 'freight.carbody_mass')
    default_dt = 0.002
    IMU_NAMES = ('imu_front', 'imu_centre', 'imu_rear')

    def __init__(self, **params):
        super().__init__(**params)
        p = self.params
        self.vehicle = p['vehicle']
        self.speed = p['speed']
        band = trk.check_band(p['wavelength_band'])
        for ch in p['irregularities']:
            if ch not in trk.CHANNELS:
                raise ParameterError('irregularities', f'entries must be among {", ".join(trk.CHANNELS)} (got {ch!r})')
        self.band = band
        ds = p['track_ds'] or min(0.25, band[0] / 8.0)
        if p['profile_csv']:
            self.track = trk.load_csv(p['profile_csv'], lead_in=p['lead_in'])
        else:
            # the same realisation for every speed and vehicle in this process (core.memo)
            key = (p['track_class'], p['track_length'], ds, band, p['psd_k'], p['track_seed'], p['lead_in'],
                   tuple(p['irregularities']))
            self.track = _TRACKS.get(key, lambda: _frozen(trk.generate(
                p['track_class'], length=p['track_length'], ds=ds, band=band, k=p['psd_k'], seed=p['track_seed'],
                lead_in=p['lead_in'], channels=tuple(p['irregularities']))))
        sub = {k.split('.', 1)[1]: v for k, v in p.items() if k.startswith(self.vehicle + '.')}
        self.vp = sub
        self.creep = p['wheelset_model'] == 'creep'
        self.contacts = []
        mbs = LinearMBS()
        if self.vehicle == 'passenger':
            self._build_passenger(mbs, sub)
        else:
            self._build_freight(mbs, sub)
        self.mbs = mbs
        self.ss = StateSpace(mbs, v_eps=sub.get('friction_velocity', 0.01))
        self.n = mbs.n
        self.nss = self.ss.nss
        self.nxm = 2 * self.n + self.nss          # mechanical state: [q, q', stick-slip sliders]
        self.joint_names = tuple(mbs.coordinate_names())
        self.input_names = tuple(e.label for e in mbs.elements if e.kind == 'actuator')
        self.nu = len(self.input_names)
        self._output_matrices()
        if self.creep:
            self._contact_setup()
        self.check_dt(self.default_dt)
        self._disc = None               # the exact discretisation: on the first step (linear analyses need none)
        self._wcache = (None, None)
        self._mon = None                            # the step path's derailment monitor
        self._delays = np.ascontiguousarray(self.wheelset_x[0] - self.wheelset_x)

    # -- geometry ---------------------------------------------------------------------
    def _track_rails(self, mbs, ws, xw, b0, kt, ct, iw):
        """Wheel-rail contacts of wheelset ws (index iw) at x = xw.

        Vertical: each wheel on its rail through the track vertical stiffness and damping.
        Lateral: track_following: each wheel tied to its rail through the track lateral
        stiffness; creep: the wheel-rail contact (creep forces, conicity, flange) of
        :mod:`admt_ros.models.wheelrail`, the flange acting on the rail's lateral stiffness.
        """
        nw = 3 * 4
        hz_l = np.zeros(nw)
        hz_r = np.zeros(nw)
        hy = np.zeros(nw)
        hc = np.zeros(nw)
        hz_l[3 * iw + 0], hz_l[3 * iw + 2] = 1.0, 0.5       # left rail = profile + crosslevel/2
        hz_r[3 * iw + 0], hz_r[3 * iw + 2] = 1.0, -0.5
        hy[3 * iw + 1] = 1.0
        hc[3 * iw + 2] = 1.0
        vertical = []
        for side, hz in ((1, hz_l), (-1, hz_r)):
            pt = (xw, side * b0, 0.0)
            mbs.rail(ws, pt, 'z', hz, kt[1], ct[1], label=f'{ws.name}_rail_z')
            vertical.append(mbs.elements[-1])
            if not self.creep:
                mbs.rail(ws, pt, 'y', hy, kt[0], ct[0], label=f'{ws.name}_rail_y')
        if self.creep:
            P, p = self.vp, self.params
            axle_load = self._axle_load()
            f11, f22, ellipse = wrl.creep_coefficients(0.5 * axle_load, P['wheel_radius'], p['rail_head_radius'],
                                                       factor=p['creep_factor'])
            self.creep_coefficients = (f11, f22, ellipse)
            c = WheelRailContact(speed=self.speed, r0=P['wheel_radius'], b=b0, conicity=P['conicity'],
                                 axle_load=axle_load, f11=f11, f22=f22, mu=p['wheel_rail_friction'],
                                 clearance=P['flange_clearance'], k_flange=kt[0], c_flange=ct[0],
                                 law=wrl.CREEP_LAWS[p['creep_law']], tread_angle=p['tread_contact_angle'],
                                 epsilon=p['contact_angle_parameter'] or P['conicity'],
                                 h_align=hy, h_cross=hc, rails=tuple(vertical))
            mbs.wheelrail(ws, xw, c, label=f'{ws.name}_wheelrail')
            self.contacts.append(c)

    def _axle_load(self):
        """Static load of one wheelset on the rails [N] (the vehicle weight over 4 axles)."""
        P = self.vp
        if self.vehicle == 'passenger':
            m = P['carbody_mass'] + 2 * P['bogie_mass'] + 4 * P['wheelset_mass']
        else:
            m = (P['carbody_mass'] + 2 * (P['bolster_mass'] + 4 * P['wedge_mass'])
                 + 4 * P['sideframe_mass'] + 4 * P['wheelset_mass'])
        return m * G / 4.0

    def _ws_dofs(self):
        return ('y', 'z', 'roll', 'yaw') if self.creep else ('y', 'z', 'roll')

    def _build_passenger(self, mbs, P):
        mbs.set_inputs(12)
        a, bw, b0 = P['bogie_semi_spacing'], P['semi_wheelbase'], P['contact_semi_spacing']
        d1, d2 = P['primary_semi_spacing'], P['secondary_semi_spacing']
        hc, hb, hs, r0 = P['carbody_cg_height'], P['bogie_cg_height'], P['secondary_height'], P['wheel_radius']
        body = mbs.body('carbody', P['carbody_mass'], P['carbody_inertia'], (0, 0, hc),
                        ('y', 'z', 'roll', 'pitch', 'yaw'), size=(2 * a + 6.0, 2.9, 2.6))
        self.carbody = body
        bogies, wheelsets, xs = [], [], []
        for i, xb in enumerate((a, -a)):
            bg = mbs.body(f'bogie{i + 1}', P['bogie_mass'], P['bogie_inertia'], (xb, 0, hb),
                          ('y', 'z', 'roll', 'pitch', 'yaw'), size=(2 * bw + 0.8, 2.2, 0.4))
            bogies.append(bg)
            for j, xw in enumerate((xb + bw, xb - bw)):
                ws = mbs.body(f'wheelset{2 * i + j + 1}', P['wheelset_mass'],
                              (P['wheelset_roll_inertia'], 1.0, P['wheelset_yaw_inertia']), (xw, 0, r0),
                              self._ws_dofs(), size=(2 * r0, 2 * b0, 2 * r0))
                wheelsets.append(ws)
                xs.append(xw)
        k1, c1 = P['primary_stiffness'], P['primary_damping']
        k2, c2 = P['secondary_stiffness'], P['secondary_damping']
        for iw, ws in enumerate(wheelsets):
            bg = bogies[iw // 2]
            xw = xs[iw]
            for side in (1, -1):
                y = side * d1
                mbs.spring(ws, (xw, y, r0), bg, (xw, y, hb), 'x', k1[0], c1[0], 'primary_x')
                mbs.spring(ws, (xw, y, r0), bg, (xw, y, r0), 'y', k1[1], c1[1], 'primary_y')
                mbs.spring(ws, (xw, y, r0), bg, (xw, y, r0), 'z', k1[2], c1[2], 'primary_z')
            self._track_rails(mbs, ws, xw, b0, P['track_stiffness'], P['track_damping'], iw)
        for ib, bg in enumerate(bogies):
            xb = bg.cog[0]
            for side in (1, -1):
                y = side * d2
                mbs.spring(bg, (xb, y, hb), body, (xb, y, hc), 'x', k2[0], c2[0], 'secondary_x')
                mbs.spring(bg, (xb, y, hs), body, (xb, y, hs), 'y', k2[1], c2[1], 'secondary_y')
                mbs.spring(bg, (xb, y, hs), body, (xb, y, hs), 'z', k2[2], c2[2], 'secondary_z')
            name = 'front' if ib == 0 else 'rear'
            mbs.actuator(bg, (xb, 0, hs), body, (xb, 0, hs), 'z', f'secondary_{name}_z')
            mbs.actuator(bg, (xb, 0, hs), body, (xb, 0, hs), 'y', f'secondary_{name}_y')
        self.bogies, self.wheelsets = bogies, wheelsets
        self.frames = []
        self.wheelset_x = np.array(xs)
        self.bogie_x = np.array([a, -a])
        self.floor_height = P['floor_height']
        self.carbody_half_length = a + 3.0

    def _build_freight(self, mbs, P):
        mbs.set_inputs(12)
        a, bw, b0 = P['bogie_semi_spacing'], P['semi_wheelbase'], P['contact_semi_spacing']
        ds, dsb = P['spring_set_semi_spacing'], P['side_bearing_semi_spacing']
        hc, hcp, hbo = P['carbody_cg_height'], P['centre_plate_height'], P['bolster_cg_height']
        hss, hsf, r0 = P['spring_set_height'], P['sideframe_cg_height'], P['wheel_radius']
        body = mbs.body('carbody', P['carbody_mass'], P['carbody_inertia'], (0, 0, hc),
                        ('y', 'z', 'roll', 'pitch', 'yaw'), size=(2 * a + 4.0, 3.1, 2.5))
        self.carbody = body
        nset = P['springs_per_set']
        ky, kz = P['spring_stiffness'][0] * nset, P['spring_stiffness'][1] * nset
        mbolster = P['bolster_mass'] + 4 * P['wedge_mass']     # 2 wedges per side
        # static load on one spring set, wedge normal and friction forces (docs/train.md)
        p_set = (P['carbody_mass'] / 4.0 + mbolster / 2.0) * G
        q_wedges = p_set * P['wedge_springs_per_set'] / nset
        f0_z = P['wedge_mu'] * q_wedges / math.tan(math.radians(P['wedge_angle']))
        f0_y = f0_z * P['wedge_lateral_factor']
        self.wedge_force = (f0_z, f0_y, p_set)
        kab, cab = P['axlebox_stiffness'], P['axlebox_damping']
        kcp, ccp = P['centre_plate_stiffness'], P['centre_plate_damping']
        bogies, frames, wheelsets, xs = [], [], [], []
        for i, xb in enumerate((a, -a)):
            bo = mbs.body(f'bolster{i + 1}', mbolster, (P['bolster_roll_inertia'], 1.0, P['bolster_yaw_inertia']),
                          (xb, 0, hbo), ('y', 'z', 'roll', 'yaw') if self.creep else ('y', 'z', 'roll'),
                          size=(0.4, 2.5, 0.3))
            bogies.append(bo)
            for side in (1, -1):
                y = side * dsb
                mbs.spring(bo, (xb, y, hcp), body, (xb, y, hcp), 'z', kcp / 2, ccp / 2, 'centre_plate_z')
            mbs.spring(bo, (xb, 0, hcp), body, (xb, 0, hcp), 'y', kcp, ccp, 'centre_plate_y')
            if self.creep:
                # bogie yaw on the body: the centre plate's friction torque T (stick-slip: yaw
                # stiffness K_cp in series with the slider) as two longitudinal elements at +-r,
                # attached at the CoG heights (no spurious pitch coupling); the side bearers'
                # friction mu_sb P at +-d_sb when preloaded (constant-contact bearers)
                r = 0.1
                T, kcp_yaw = P['centre_plate_friction_torque'], P['centre_plate_stick_stiffness']
                if T > 0:
                    for side in (1, -1):
                        mbs.stick_slip(bo, (xb, side * r, hbo), body, (xb, side * r, hc), 'x',
                                       kcp_yaw / (2 * r * r), T / (2 * r), 'centre_plate_yaw')
                f_sb = P['side_bearer_friction'] * P['side_bearer_preload']
                if f_sb > 0:
                    for side in (1, -1):
                        mbs.stick_slip(bo, (xb, side * dsb, hbo), body, (xb, side * dsb, hc), 'x',
                                       P['wedge_stick_stiffness'], f_sb, 'side_bearer_x')
            sfs = []
            for side, tag in ((1, 'L'), (-1, 'R')):
                y = side * ds
                # creep model: the side frames also move along x and yaw (bogie yaw and warp)
                sf = mbs.body(f'sideframe{i + 1}{tag}', P['sideframe_mass'],
                              (1.0, P['sideframe_pitch_inertia'], P['sideframe_pitch_inertia']), (xb, y, hsf),
                              ('y', 'z', 'pitch', 'x', 'yaw') if self.creep else ('y', 'z', 'pitch'),
                              size=(2 * bw + 0.6, 0.2, 0.35))
                sfs.append(sf)
                frames.append(sf)
                mbs.spring(sf, (xb, y, hss), bo, (xb, y, hss), 'z', kz, 0.0, 'spring_set_z')
                if not self.creep:
                    mbs.spring(sf, (xb, y, hss), bo, (xb, y, hss), 'y', ky, 0.0, 'spring_set_y')
                    mbs.friction(sf, (xb, y, hss), bo, (xb, y, hss), 'z', f0_z, 'wedge_z')
                    if f0_y > 0:
                        mbs.friction(sf, (xb, y, hss), bo, (xb, y, hss), 'y', f0_y, 'wedge_y')
                else:
                    # the two wedges of a set sit ahead of and behind the bolster (x = xb +- e),
                    # pressed on the side-frame columns by the normal force N of their springs.
                    # Each is a stick-slip element (stiffness k_w in series with a slider) in
                    # each direction: vertical and lateral on the column face (limits mu N and
                    # wedge_lateral_factor mu N) and longitudinal (the wedge rides its slope
                    # when the column moves it along x: limit mu N). The geometry gives the
                    # in-plane couples: the x elements at +-d_s (the two side frames) resist the
                    # bogie's warp (lozenging) with 4 k_w d_s^2 while stuck and with the Coulomb
                    # couple 4 mu N d_s while they slide; the y elements at +-e a side frame's
                    # yaw against the bolster (2 k_w e^2, 2 mu N e). The spring nest's shear
                    # (k_y of the coils, half the set fore and aft) acts in parallel.
                    e, kw = P['wedge_semi_spacing'], P['wedge_stick_stiffness']
                    fw_z, fw_y = f0_z / 2, f0_y / 2                    # one wedge
                    for xe in (xb + e, xb - e):
                        mbs.spring(sf, (xe, y, hss), bo, (xe, y, hss), 'y', ky / 2, 0.0, 'spring_set_y')
                        mbs.stick_slip(sf, (xe, y, hss), bo, (xe, y, hss), 'z', kw, fw_z, 'wedge_z')
                        mbs.stick_slip(sf, (xe, y, hss), bo, (xe, y, hss), 'y', kw, fw_y, 'wedge_y')
                        mbs.stick_slip(sf, (xe, y, hsf), bo, (xe, y, hbo), 'x', kw, fw_z, 'wedge_x')
                    # longitudinal side frame - bolster: the spring-set shear (k_x = k_y of the
                    # coil springs), at the CoG heights of the two bodies
                    mbs.spring(sf, (xb, y, hsf), bo, (xb, y, hbo), 'x', ky, 0.0, 'spring_set_x')
            name = 'front' if i == 0 else 'rear'
            mbs.actuator(bo, (xb, 0, hcp), body, (xb, 0, hcp), 'z', f'secondary_{name}_z')
            mbs.actuator(bo, (xb, 0, hcp), body, (xb, 0, hcp), 'y', f'secondary_{name}_y')
            for j, xw in enumerate((xb + bw, xb - bw)):
                iw = 2 * i + j
                ws = mbs.body(f'wheelset{iw + 1}', P['wheelset_mass'],
                              (P['wheelset_roll_inertia'], 1.0, P['wheelset_yaw_inertia']),
                              (xw, 0, r0), self._ws_dofs(), size=(2 * r0, 2 * b0, 2 * r0))
                wheelsets.append(ws)
                xs.append(xw)
                for sf in sfs:
                    y = sf.cog[1]
                    mbs.spring(ws, (xw, y, r0), sf, (xw, y, r0), 'z', kab, cab, 'axlebox_z')
                    mbs.spring(ws, (xw, y, r0), sf, (xw, y, r0), 'y', kab, cab, 'axlebox_y')
                    if self.creep:      # wheelset yaw against the side frames' pedestals
                        mbs.spring(ws, (xw, y, r0), sf, (xw, y, hsf), 'x', kab, cab, 'axlebox_x')
                self._track_rails(mbs, ws, xw, b0, P['track_stiffness'], P['track_damping'], iw)
        self.bogies, self.frames, self.wheelsets = bogies, frames, wheelsets
        self.wheelset_x = np.array(xs)
        self.bogie_x = np.array([a, -a])
        self.floor_height = P['floor_height']
        self.carbody_half_length = a + 2.0

    def _contact_setup(self):
        """Constants of the wheel-rail outputs (creep model)."""
        p = self.params
        c0 = self.contacts[0]
        self.axle_load = c0.axle_load
        self.nadal_limit = wrl.nadal_limit(p['flange_angle'], p['wheel_rail_friction'])
        # EN 14363: alpha = 1 for coaches and locomotives, 0.85 for wagons
        self.prudhomme_alpha = 0.85 if self.vehicle == 'freight' else 1.0
        self.prudhomme_limit = wrl.prudhomme_limit(c0.axle_load, self.prudhomme_alpha)
        self.flange_penetration_limit = p['flange_height'] / math.tan(math.radians(p['flange_angle']))
        self._wr_par = np.ascontiguousarray(self.ss.wr['par'])
        self._wr_extra = np.array([[c.contact_angle_slope() / c.b, math.tan(c.tread_angle)]
                                   for c in self.contacts])
        names = [f'wheelset{i + 1}' for i in range(len(self.contacts))]
        self.wheel_force_labels = tuple(f'{n}_{side}_{q}' for n in names for side in ('left', 'right')
                                        for q in ('Y', 'Q'))
        self.quotient_labels = tuple(f'{n}_{side}' for n in names for side in ('left', 'right')) + ('max', 'nadal_limit')
        self.lateral_sum_labels = tuple(names) + ('max_abs', 'prudhomme_limit')

    def wheel_rail(self, t, X):
        """Wheel-rail forces at times t (N,) and states X (N, nx) (creep model).

        Returns dict: ``Y`` (N, 4, 2) lateral force of each wheel on its rail, positive
        outward (toward the field side), ``Q`` (N, 4, 2) vertical wheel load, ``YQ`` = Y/Q
        (Q floored at 1 % of the static wheel load; ``unloaded`` counts those samples),
        ``H`` (N, 4) the wheelset's lateral force on the track Y_left - Y_right, ``y``
        (N, 4) the wheelsets' lateral displacements relative to the rails, and the limits
        ``nadal``, ``prudhomme``. Wheels: [left, right] = [+y, -y] side.
        """
        if not self.creep:
            raise ModelError('wheel-rail forces need wheelset_model: creep')
        t = np.atleast_1d(np.asarray(t, float))
        X = np.atleast_2d(np.asarray(X, float))
        if t.size == 1:              # the step path: the compiled single-instant sampler
            t0 = float(t[0])
            W = self._excite(t0)[None]
            Wd = ((self._excite(t0 + RATE_H) - self._excite(t0 - RATE_H)) / (2 * RATE_H))[None]
        else:
            W = self.excitation(t)
            Wd = (self.excitation(t + RATE_H) - self.excitation(t - RATE_H)) / (2 * RATE_H)
        Z, dQ = self.ss.channels(X, W, Wd)
        Y = np.empty(dQ.shape)
        Q = np.empty(dQ.shape)
        wrl.wheel_loads(np.ascontiguousarray(Z), np.ascontiguousarray(dQ), self._wr_par, self._wr_extra, Y, Q)
        q_min = 0.01 * 0.5 * self.axle_load
        YQ = Y / np.maximum(Q, q_min)
        return {'Y': Y, 'Q': Q, 'YQ': YQ, 'H': Y[..., 0] - Y[..., 1], 'unloaded': int(np.sum(Q < q_min)),
                'y': Z[..., 2], 'nadal': self.nadal_limit, 'prudhomme': self.prudhomme_limit}

    # -- derailment: a result, not a ratio --------------------------------------------------
    def _window(self, dt):
        return max(1, int(round(DERAILMENT_WINDOW_M / (self.speed * dt))))

    def derailment(self, t, wheel, dt=None):
        """Derailment flags of a run (creep model) from :meth:`wheel_rail` at samples t.

        A wheelset is derailed once its flange penetration (lateral displacement beyond the
        flange clearance, into the lateral flange spring that stands for the rail's give)
        passes ``flange_penetration_limit`` = flange_height / tan(flange_angle) (the lateral
        travel that takes a wheel from flange root to flange tip against a rigid rail), or
        once a wheel's Y/Q over the trailing 2 m of track (quotient of the running means of Y
        and Q) passes Nadal's limit. Every sample from the first such one on is marked.
        Returns dict: ``derailed`` (N,) bool, ``time_s`` (first, or None), ``cause``,
        ``wheelset``, ``max_flange_penetration_m``, ``max_y_over_q_2m``, the limits.
        """
        t = np.asarray(t, float)
        dt = self.default_dt if dt is None else dt
        n = self._window(dt)
        pen = np.maximum(np.abs(wheel['y']) - self.vp['flange_clearance'], 0.0)          # (N, 4)
        Y, Q = wheel['Y'], wheel['Q']
        cY = np.cumsum(np.concatenate([np.zeros((1,) + Y.shape[1:]), Y]), axis=0)
        cQ = np.cumsum(np.concatenate([np.zeros((1,) + Q.shape[1:]), Q]), axis=0)
        hi = np.arange(1, len(t) + 1)
        lo = np.maximum(hi - n, 0)
        yq = (cY[hi] - cY[lo]) / np.maximum(cQ[hi] - cQ[lo], 0.01 * 0.5 * self.axle_load * (hi - lo)[:, None, None])
        return self._derailment_result(t, pen, yq)

    def _derailment_result(self, t, pen, yq):
        by_pen = pen.max(axis=1) > self.flange_penetration_limit
        by_yq = yq.reshape(len(t), -1).max(axis=1) > self.nadal_limit
        hit = by_pen | by_yq
        derailed = np.maximum.accumulate(hit) if hit.size else hit
        out = {'derailed': derailed, 'time_s': None, 'cause': None, 'wheelset': None,
               'max_flange_penetration_m': float(pen.max()) if pen.size else 0.0,
               'max_y_over_q_2m': float(yq.max()) if yq.size else 0.0,
               'flange_penetration_limit_m': self.flange_penetration_limit, 'nadal_limit': self.nadal_limit,
               'window_m': DERAILMENT_WINDOW_M}
        if hit.any():
            k = int(np.argmax(hit))
            out['time_s'] = float(t[k])
            out['cause'] = 'flange penetration' if by_pen[k] else 'Y/Q (2 m) over Nadal'
            w = pen[k] if by_pen[k] else yq[k].max(axis=-1)
            out['wheelset'] = int(np.argmax(w)) + 1
        return out

    def _monitor_step(self, t, x, t1, xs):
        """The step path's twin of :meth:`derailment`: trailing 2 m sums of Y and Q, the
        latch. A run (a step from t = 0, or one that does not follow the last) restarts it."""
        m = self._mon
        dt = t1 - t
        if m is None or abs(t1 - dt - m['t']) > 1e-9 * max(1.0, t1):
            n = self._window(dt)
            m = self._mon = {'t': 0.0, 'n': n, 'buf': np.zeros((n, 4, 2, 2)), 'k': 0, 'sum': np.zeros((4, 2, 2)),
                             'derailed': False, 'time_s': None, 'cause': None, 'wheelset': None,
                             'max_pen': 0.0, 'max_yq': 0.0}
            self._monitor_sample(m, t, x)      # the run's first sample (the batch path has it too)
        self._monitor_sample(m, t1, xs)

    def _monitor_sample(self, m, t, xs):
        r = self.wheel_rail(np.array([t]), xs[None])
        yq_now = np.stack([r['Y'][0], r['Q'][0]], axis=-1)            # (4, 2, 2)
        i = m['k'] % m['n']
        m['sum'] += yq_now - m['buf'][i]
        m['buf'][i] = yq_now
        m['k'] += 1
        cnt = min(m['k'], m['n'])
        yq = m['sum'][..., 0] / np.maximum(m['sum'][..., 1], 0.01 * 0.5 * self.axle_load * cnt)
        pen = np.maximum(np.abs(r['y'][0]) - self.vp['flange_clearance'], 0.0)
        m['t'] = t
        m['max_pen'] = max(m['max_pen'], float(pen.max()))
        m['max_yq'] = max(m['max_yq'], float(yq.max()))
        if not m['derailed']:
            res = self._derailment_result(np.array([t]), pen[None], yq[None])
            if res['time_s'] is not None:
                m.update(derailed=True, time_s=res['time_s'], cause=res['cause'], wheelset=res['wheelset'])

    def _output_matrices(self):
        n = self.n
        ss = self.ss
        body = self.carbody
        rows = []
        for xp in (self.bogie_x[0], 0.0, self.bogie_x[1]):
            J = self.mbs.point_jacobian(body, (xp, 0.0, self.floor_height))
            rows.append(J)
        J = np.vstack(rows)                                 # (9, n): x,y,z of 3 points
        acc_x = np.hstack([-ss.Minv @ ss.K, -ss.Minv @ ss.C])  # q'' from the state
        self.C_acc = J @ acc_x
        self.D_acc = J @ ss.Bu[n:] if self.nu else np.zeros((9, 0))   # Bu is already M^-1 Bu
        self._Bu_gen = ss.M @ ss.Bu[n:]                               # generalized actuator forces
        for name, B in (('track', ss.B0[n:]), ('track rate', ss.B1[n:])):
            if B.size and np.max(np.abs(J @ B)) > 0:
                raise RuntimeError(f'car body acceleration has a direct {name} feed-through')
        # friction acting on the car body itself (the freight creep model's centre-plate
        # yaw friction): its force f(v) = -F0 tanh(v / v_eps) at the output instant
        self._acc_friction = None
        if ss.Bf.size and np.max(np.abs(J @ ss.Bf[n:])) > 0:
            on_body = np.flatnonzero(np.max(np.abs(J @ ss.Bf[n:]), axis=0) > 0)
            self._acc_friction = (np.ascontiguousarray(ss.Gf[on_body]), ss.F0[on_body], ss.v_eps,
                                  np.ascontiguousarray((J @ ss.Bf[n:])[:, on_body]))
        # stick-slip elements acting on the car body (creep freight: centre plate, side
        # bearers): their force -k (g q - s) is linear in [x, sliders]
        self.C_slider = np.zeros((9, self.nss))
        if self.nss:
            Js = J @ ss.Bs[n:]                                       # (9, nss) per unit force
            if np.max(np.abs(Js)) > 0:
                self.C_acc = self.C_acc - Js @ (ss.Kss[:, None] * ss.Gs)
                self.C_slider = Js * ss.Kss[None, :]
        i_roll = body.offset + body.dofs.index('roll')
        i_pitch = body.offset + body.dofs.index('pitch')
        self._i_roll, self._i_pitch = i_roll, i_pitch

    # -- checks --------------------------------------------------------------------------
    def check_dt(self, dt: float) -> None:
        """Refuse a control period the track band / IMU rate cannot live with."""
        if dt > MAX_DT:
            raise ParameterError('dt', f'must be <= {MAX_DT:g} s so the IMU outputs reach 200 Hz (got {dt:g})')
        fmax = self.speed / self.band[0]
        if fmax >= 0.5 / dt:
            raise ParameterError('wavelength_band', f'shortest wavelength {self.band[0]:g} m at {self.speed:g} m/s '
                                 f'is {fmax:.1f} Hz, above the Nyquist frequency {0.5 / dt:.1f} Hz of dt = {dt:g} s')
        if self.band[0] < 2 * self.track.ds:
            raise ParameterError('wavelength_band', f'shortest wavelength {self.band[0]:g} m is below twice the track grid step {self.track.ds:g} m')

    def _disc_for(self, dt):
        d = self._disc
        if d is None or abs(d.dt - dt) > 1e-12:
            self.check_dt(dt)
            d = self._disc = self.ss.discretise(dt)
        return d

    # -- excitation ------------------------------------------------------------------
    def wheel_positions(self, t):
        """Track position of each wheelset at time(s) t: (..., 4)."""
        t = np.asarray(t, dtype=float)
        delay = self.wheelset_x[0] - self.wheelset_x
        return self.speed * t[..., None] - delay

    def excitation(self, t) -> np.ndarray:
        """Track inputs w at time(s) t: (..., 12) = per wheelset [profile, alignment, crosslevel]."""
        s = self.wheel_positions(t)
        ch = self.track.sample(s)                   # (3, ..., 4)
        if ch.ndim == 2:                            # one instant (the step path)
            return ch.T.reshape(12)
        w = np.moveaxis(ch, 0, -1)                  # (..., 4, 3)
        return w.reshape(w.shape[:-2] + (12,))

    def _excite(self, t):
        return excite_one(self.track.stacked(), self.track.ds, self.track.lead_in, self.speed, float(t),
                          self._delays)

    # -- PlantModel --------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        return np.zeros(self.nxm + self.nu)

    def step(self, t, x, u, dt):
        d = self._disc_for(dt)
        u = np.asarray(u, dtype=float).reshape(self.nu)
        if not math.isfinite(float(u.sum())):
            raise ModelError('non-finite actuator command')
        tc, wc = self._wcache
        w0 = wc if tc == t else self._excite(t)
        t1 = (int(round(t * 1e9)) + int(round(dt * 1e9))) * 1e-9   # = t_of(k + 1)
        w1 = self._excite(t1)
        self._wcache = (t1, w1)
        xs = advance(d, np.ascontiguousarray(x[:self.nxm]), w0, w1, u)
        if self.creep:
            self._monitor_step(t, x[:self.nxm], t1, xs)
        return np.concatenate([xs, u])

    def joint_efforts(self, t, x, u):
        """Generalized actuator force on every coordinate (N or N m), joint_names order."""
        return self._Bu_gen @ np.asarray(u, dtype=float).reshape(self.nu)

    def measure(self, x):
        return x[:self.n].copy(), x[self.n:2 * self.n].copy()

    def accelerations(self, X) -> np.ndarray:
        """(..., 3, 3) floor accelerations [point (front, centre, rear), axis (x, y, z)]."""
        X = np.asarray(X, dtype=float)
        a = X[..., :2 * self.n] @ self.C_acc.T
        if self.nss:
            a = a + X[..., 2 * self.n:self.nxm] @ self.C_slider.T
        if self.nu:
            a = a + X[..., self.nxm:] @ self.D_acc.T
        if self._acc_friction is not None:
            Gf, F0, v_eps, Jf = self._acc_friction
            f = -F0 * np.tanh((X[..., :2 * self.n] @ Gf.T) / v_eps)
            a = a + f @ Jf.T
        a = a.reshape(X.shape[:-1] + (3, 3))
        if self.params['imu_gravity']:
            a = a.copy()
            a[..., 2] += G
            a[..., 1] += G * X[..., self._i_roll][..., None]
            a[..., 0] -= G * X[..., self._i_pitch][..., None]
        return a

    def output_kinds(self):
        kinds = dict.fromkeys(self.IMU_NAMES, 'imu')
        if self.creep:
            kinds.update(wheel_forces='vector', derailment_quotient='vector', lateral_force_sum='vector')
        return kinds

    def outputs(self, t, x):
        a = self.accelerations(x)
        out = {name: Output('imu', a[i], ('x', 'y', 'z'), frame='carbody')
               for i, name in enumerate(self.IMU_NAMES)}
        if self.creep:
            r = self.wheel_rail(t, x)
            yq = r['YQ'][0].reshape(-1)
            h = r['H'][0]
            out['wheel_forces'] = Output('vector', np.stack([r['Y'][0], r['Q'][0]], axis=-1).reshape(-1),
                                         self.wheel_force_labels, frame='track')
            out['derailment_quotient'] = Output('vector', np.concatenate((yq, (yq.max(), self.nadal_limit))),
                                                self.quotient_labels, frame='track')
            out['lateral_force_sum'] = Output('vector', np.concatenate((h, (np.abs(h).max(), self.prudhomme_limit))),
                                              self.lateral_sum_labels, frame='track')
        return out

    def diagnostics(self, t, x):
        s = float(self.speed * t)
        w = self.excitation(t)
        out = {'track_position': s, 'profile_front': float(w[0]), 'alignment_front': float(w[1]),
               'crosslevel_front': float(w[2])}
        if self.creep:
            m = self._mon or {}
            # 'fault:' keys: the plant node raises the status to WARN and logs it (docs/train.md 9.5)
            out['fault:derailed'] = float(bool(m.get('derailed')))
            out['derailment_time'] = float(m['time_s']) if m.get('time_s') is not None else -1.0
            out['derailed_wheelset'] = float(m.get('wheelset') or 0)
            out['derailment_by_flange_penetration'] = float(m.get('cause') == 'flange penetration')
            out['max_flange_penetration'] = float(m.get('max_pen', 0.0))
            out['flange_penetration_limit'] = self.flange_penetration_limit
            out['max_y_over_q_2m'] = float(m.get('max_yq', 0.0))
            out['nadal_limit'] = self.nadal_limit
        return out

    def marker_note(self) -> str:
        return f'suspension deflections magnified {self.params["marker_exaggeration"]:g}x (marker_exaggeration)'

    def marker_key(self) -> list:
        """(label, colour) of every colour the markers use (admt-ros draw's colour key)."""
        return [('car body', (0.2, 0.5, 0.9)), ('bogies and side frames' if self.frames else 'bogies', (0.8, 0.4, 0.1)),
                ('wheelsets', (0.3, 0.3, 0.3))]

    def _body_poses(self, t, coords):
        """(body, position, quaternion, dof values) of every body at sim time t, deflections
        magnified by ``marker_exaggeration`` (visible at vehicle scale; drawing and frames agree)."""
        q = np.asarray(coords, float)[:self.n] * self.params['marker_exaggeration']
        s = self.speed * t
        for b in [self.carbody] + list(self.bogies) + list(self.frames) + list(self.wheelsets):
            vals = dict(zip(b.dofs, q[b.offset:b.offset + len(b.dofs)]))
            pos = np.array([b.cog[0] + s + vals.get('x', 0.0), b.cog[1] + vals.get('y', 0.0), b.cog[2] + vals.get('z', 0.0)])
            yield b, pos, _small_quat(vals.get('roll', 0.0), vals.get('pitch', 0.0), vals.get('yaw', 0.0)), vals

    def body_frames(self, t, position):
        """world -> <body> for every rigid body (carbody, bogies, side frames, wheelsets: the
        link names are the bodies' names) at its centre of mass moving along the track at the
        vehicle's speed, deflections magnified as in ``markers``."""
        from ..core.frames import FrameSpec
        return [FrameSpec('world', b.name, tuple(float(v) for v in pos), tuple(float(v) for v in quat))
                for b, pos, quat, _ in self._body_poses(t, position)]

    def markers(self, t, x):
        out = []
        for i, (b, pos, quat, vals) in enumerate(self._body_poses(t, x)):
            if b.name.startswith('wheelset'):
                # axle along y: rotate the cylinder's z axis onto y, then the wheelset roll
                qa = _quat_mul(_small_quat(vals.get('roll', 0.0), 0.0, vals.get('yaw', 0.0)),
                               (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)))
                out.append(MarkerSpec('wheelsets', i, 'cylinder', pos[None], scale=(b.size[0], b.size[0], b.size[1]),
                                      color=(0.3, 0.3, 0.3, 1.0), orientation=qa))
            else:
                color = (0.2, 0.5, 0.9, 0.8) if b.name == 'carbody' else (0.8, 0.4, 0.1, 1.0)
                out.append(MarkerSpec('bodies', i, 'cube', pos[None], scale=tuple(b.size), color=color,
                                      orientation=quat))
        return out

    # -- batch fast path ----------------------------------------------------------------
    def simulate_fast(self, duration: float, dt: float | None = None, u=None, x0=None, t0: float = 0.0):
        """The whole run in one compiled loop (same discretisation and inputs as ``step``).

        Returns dict with ``t`` (N,), ``x`` (N, nx), ``acc`` (N, 3, 3) floor accelerations
        and, for the creep model, ``wheel`` (:meth:`wheel_rail`) and ``derailment``
        (:meth:`derailment`, over this record). ``x0``: start state (default rest) at time
        ``t0`` (a record continued from the last state of another is the same run).
        """
        from ..core.sim import dt_to_ns, t_of
        dt_ns = dt_to_ns(self.default_dt if dt is None else dt)
        n_steps = int(round(duration * 1e9 / dt_ns))
        dt_s = dt_ns * 1e-9
        d = self._disc_for(dt_s)
        k = np.arange(n_steps + 1)
        k0 = int(round(t0 * 1e9 / dt_ns))           # whole steps: t identical to one run from 0
        t = ((k + k0) * dt_ns) * 1e-9
        assert t_of(n_steps + k0, dt_ns) == t[-1]
        W = self.excitation(t)
        U = np.zeros((n_steps + 1, self.nu)) if u is None else np.broadcast_to(np.asarray(u, float), (n_steps + 1, self.nu))
        x0 = np.zeros(self.nxm) if x0 is None else np.asarray(x0, float)[:self.nxm]
        X = run_block(d, x0, W, U)
        Xf = np.hstack([X, np.vstack([np.zeros((1, self.nu)), U[:-1]])]) if self.nu else X
        out = {'t': t, 'x': Xf, 'acc': self.accelerations(Xf)}
        if self.creep:
            out['wheel'] = self.wheel_rail(t, Xf)
            out['derailment'] = self.derailment(t, out['wheel'], dt_s)
        return out

    def natural_frequencies(self):
        if self.creep:
            raise ModelError('natural_frequencies: undamped modes of the track-following model only; '
                             'use linear_modes() for the creep model')
        f, _ = self.ss.modes()
        return f

    def linear_modes(self, friction='stuck'):
        """Eigenvalues of the linear model (creep: Kalker linear, flange open): (damping ratio,
        frequency [Hz], eigenvalue) of every oscillatory mode, least damped first.

        ``friction='stuck'`` (alias ``'locked'``): every stick-slip element (creep freight:
        wedges, centre plate, side bearers) sticks at its stick stiffness: the linearisation
        of the model at rest, valid while no element reaches its slip limit; smoothed-Coulomb
        elements (track-following freight) as a stiff contact spring (the axle-box contact
        stiffness of Table 4, ``freight.axlebox_stiffness``). ``'sliding'``: friction-free,
        no element carries anything (not a critical speed of the vehicle: the wheelsets are
        then restrained by the spring nests' shear only, docs/train.md 9.8). ``'tangent'``:
        the smoothed law's tangent at rest, a damper F0 / v_eps.
        """
        if friction not in ('stuck', 'locked', 'sliding', 'tangent'):
            raise ParameterError('friction', f"must be 'stuck', 'locked', 'sliding' or 'tangent' (got {friction!r})")
        ss = self.ss
        n = self.n
        A = ss.A.copy()
        if friction in ('stuck', 'locked') and ss.nss:
            g = ss.Gs[:, :n]
            A[n:, :n] -= ss.Minv @ (g.T @ (ss.Kss[:, None] * g))
        if len(ss.F0) and friction != 'sliding':
            if friction == 'tangent':
                A += ss.Bf @ np.diag(-ss.F0 / ss.v_eps) @ ss.Gf
            else:
                g = ss.Gf[:, n:]                        # relative displacement rows (= velocity rows)
                k_lock = self.vp.get('axlebox_stiffness', 1e8)
                A[n:, :n] -= ss.Minv @ (k_lock * g.T @ g)
        eig = np.linalg.eigvals(A)
        osc = eig[eig.imag > 2 * np.pi * 0.05]
        zeta = -osc.real / np.abs(osc)
        order = np.argsort(zeta)
        return [(float(zeta[i]), float(osc[i].imag / (2 * np.pi)), complex(osc[i])) for i in order]


def _small_quat(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)
