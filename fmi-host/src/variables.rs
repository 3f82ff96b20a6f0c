//! The plant's inputs and outputs as FMU variables: [`VariableNames`] (configuration: which
//! FMU variable is which plant signal) resolved once against an FMU into a
//! [`VariableMap`] of value references, with the groups the FMU does not have absent.
//!
//! Inputs: the commanded joints `q` (8, required) and the cable health (4, optional).
//! Outputs: the true pose (3, required); velocity (3), joints (8), slider velocities (4),
//! tensions (4), stiffness (4), health (4), and the FMU's own measurement (pose 3, joints
//! 8: an FMU with its own noise stream, like our exported plant), each all there or
//! absent. A group half present is an error: a map that silently drops half a signal is a
//! configuration mistake.
//!
//! Plain `f64` arrays, no plant types: the adapter in the root package converts.

use crate::description::{Causality, ValueRef};
use crate::error::Error;
use crate::fmu::Fmu;
use crate::instance::Instance;

/// FMU variable names of the plant's signals, as the caller names them: this crate knows no
/// particular FMU's names (the run-time core's `rcdpr_names` are our own plant FMU's).
#[derive(Debug, Clone, PartialEq)]
pub struct VariableNames {
    /// Commanded joints `[l_s A..D, l_c A..D]` (inputs, m).
    pub q: [String; 8],
    /// Cable health, 1 healthy → 0 failed (inputs).
    pub health: [String; 4],
    /// Pose `[x, y, φ]` (outputs, m, m, rad).
    pub pose: [String; 3],
    /// Velocity `[ẋ, ẏ, φ̇]` (outputs).
    pub velocity: [String; 3],
    /// Realized joints (outputs, m).
    pub joints: [String; 8],
    /// Slider velocities (outputs, m/s).
    pub slider_vel: [String; 4],
    /// Cable tensions (outputs, N).
    pub tension: [String; 4],
    /// Cable stiffness (outputs, N/m).
    pub stiffness: [String; 4],
    /// Cable health as the FMU applies it (outputs).
    pub health_out: [String; 4],
    /// The FMU's measured pose (outputs, with its own noise).
    pub meas_pose: [String; 3],
    /// The FMU's measured joints `[l_s A..D, l_c A..D]` (outputs, with its own noise).
    pub meas_joints: [String; 8],
}

/// The plant's signals as value references of one FMU; `None`: the FMU does not have them.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableMap {
    /// Commanded joints (inputs).
    pub q: [ValueRef; 8],
    /// Cable health (inputs).
    pub health: Option<[ValueRef; 4]>,
    /// Pose (outputs).
    pub pose: [ValueRef; 3],
    /// Velocity.
    pub velocity: Option<[ValueRef; 3]>,
    /// Realized joints.
    pub joints: Option<[ValueRef; 8]>,
    /// Slider velocities.
    pub slider_vel: Option<[ValueRef; 4]>,
    /// Tensions.
    pub tension: Option<[ValueRef; 4]>,
    /// Stiffness.
    pub stiffness: Option<[ValueRef; 4]>,
    /// Health as applied.
    pub health_out: Option<[ValueRef; 4]>,
    /// The FMU's measured pose.
    pub meas_pose: Option<[ValueRef; 3]>,
    /// The FMU's measured joints.
    pub meas_joints: Option<[ValueRef; 8]>,
    /// Every output reference in the order of [`Outputs`], for one get call.
    all_outputs: Vec<ValueRef>,
}

/// The outputs read at one instant; `None` where the FMU has no such variables.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Pose `[x, y, φ]`.
    pub pose: [f64; 3],
    /// Velocity `[ẋ, ẏ, φ̇]`.
    pub velocity: Option<[f64; 3]>,
    /// Realized joints.
    pub joints: Option<[f64; 8]>,
    /// Slider velocities.
    pub slider_vel: Option<[f64; 4]>,
    /// Tensions.
    pub tension: Option<[f64; 4]>,
    /// Stiffness.
    pub stiffness: Option<[f64; 4]>,
    /// Health as applied.
    pub health: Option<[f64; 4]>,
    /// The FMU's measured pose.
    pub meas_pose: Option<[f64; 3]>,
    /// The FMU's measured joints.
    pub meas_joints: Option<[f64; 8]>,
}

fn group<const N: usize>(
    fmu: &Fmu,
    names: &[String; N],
    what: &str,
    input: bool,
) -> Result<Option<[ValueRef; N]>, Error> {
    let mut found = [None; N];
    for (slot, name) in found.iter_mut().zip(names) {
        *slot = fmu.try_real(name)?;
        if slot.is_some() && input {
            let v = fmu.description().variable(name).expect("resolved");
            if v.causality != Causality::Input {
                return Err(Error::BadVariable {
                    fmu: fmu.name().to_owned(),
                    name: name.clone(),
                    reason: format!(
                        "is mapped to the plant input {what} but its causality is {:?}, not input",
                        v.causality
                    ),
                });
            }
        }
    }
    let present = found.iter().filter(|v| v.is_some()).count();
    if present == 0 {
        return Ok(None);
    }
    if present < N {
        let missing: Vec<&str> =
            names.iter().zip(&found).filter(|(_, v)| v.is_none()).map(|(n, _)| n.as_str()).collect();
        return Err(Error::BadVariable {
            fmu: fmu.name().to_owned(),
            name: missing.join(", "),
            reason: format!("missing: the FMU has {present} of the {N} variables of {what}"),
        });
    }
    Ok(Some(found.map(|v| v.expect("all present"))))
}

fn required<T>(fmu: &Fmu, g: Option<T>, names: &[String], what: &str) -> Result<T, Error> {
    g.ok_or_else(|| Error::UnknownVariable {
        fmu: fmu.name().to_owned(),
        name: format!("{} ({what})", names.join(", ")),
    })
}

impl VariableMap {
    /// Resolves `names` against `fmu`. Inputs must have causality `input`; outputs may be
    /// any readable real variable (output, local, parameter).
    pub fn resolve(fmu: &Fmu, names: &VariableNames) -> Result<VariableMap, Error> {
        let q = required(fmu, group(fmu, &names.q, "q", true)?, &names.q, "commanded joints")?;
        let pose = required(fmu, group(fmu, &names.pose, "pose", false)?, &names.pose, "pose")?;
        let mut m = VariableMap {
            q,
            health: group(fmu, &names.health, "health", true)?,
            pose,
            velocity: group(fmu, &names.velocity, "velocity", false)?,
            joints: group(fmu, &names.joints, "joints", false)?,
            slider_vel: group(fmu, &names.slider_vel, "slider_vel", false)?,
            tension: group(fmu, &names.tension, "tension", false)?,
            stiffness: group(fmu, &names.stiffness, "stiffness", false)?,
            health_out: group(fmu, &names.health_out, "health_out", false)?,
            meas_pose: group(fmu, &names.meas_pose, "meas_pose", false)?,
            meas_joints: group(fmu, &names.meas_joints, "meas_joints", false)?,
            all_outputs: Vec::new(),
        };
        let mut all = m.pose.to_vec();
        for g in [
            m.velocity.as_ref().map(|a| &a[..]),
            m.joints.as_ref().map(|a| &a[..]),
            m.slider_vel.as_ref().map(|a| &a[..]),
            m.tension.as_ref().map(|a| &a[..]),
            m.stiffness.as_ref().map(|a| &a[..]),
            m.health_out.as_ref().map(|a| &a[..]),
            m.meas_pose.as_ref().map(|a| &a[..]),
            m.meas_joints.as_ref().map(|a| &a[..]),
        ]
        .into_iter()
        .flatten()
        {
            all.extend_from_slice(g);
        }
        m.all_outputs = all;
        Ok(m)
    }

    /// Sets the inputs: `q`, and `health` if given and the FMU has health inputs (whether a
    /// health schedule without health inputs is an error is the caller's decision: see
    /// [`VariableMap::health`]).
    pub fn write_inputs(&self, inst: &mut Instance, q: &[f64; 8], health: Option<&[f64; 4]>) -> Result<(), Error> {
        match (self.health, health) {
            (Some(h_vr), Some(h)) => {
                let mut vrs = [ValueRef(0); 12];
                let mut vals = [0.0; 12];
                vrs[..8].copy_from_slice(&self.q);
                vrs[8..].copy_from_slice(&h_vr);
                vals[..8].copy_from_slice(q);
                vals[8..].copy_from_slice(h);
                inst.set_values(&vrs, &vals)
            }
            _ => inst.set_values(&self.q, q),
        }
    }

    /// Reads every output the FMU has, in one get call.
    pub fn read_outputs(&self, inst: &mut Instance) -> Result<Outputs, Error> {
        let mut buf = [0.0; 3 + 3 + 8 + 4 + 4 + 4 + 4 + 3 + 8];
        let vals = &mut buf[..self.all_outputs.len()];
        inst.get_into(&self.all_outputs, vals)?;
        let mut rest: &[f64] = vals;
        fn take<const N: usize>(rest: &mut &[f64]) -> [f64; N] {
            let (head, tail) = rest.split_at(N);
            *rest = tail;
            head.try_into().expect("length N")
        }
        let pose = take::<3>(&mut rest);
        Ok(Outputs {
            pose,
            velocity: self.velocity.map(|_| take::<3>(&mut rest)),
            joints: self.joints.map(|_| take::<8>(&mut rest)),
            slider_vel: self.slider_vel.map(|_| take::<4>(&mut rest)),
            tension: self.tension.map(|_| take::<4>(&mut rest)),
            stiffness: self.stiffness.map(|_| take::<4>(&mut rest)),
            health: self.health_out.map(|_| take::<4>(&mut rest)),
            meas_pose: self.meas_pose.map(|_| take::<3>(&mut rest)),
            meas_joints: self.meas_joints.map(|_| take::<8>(&mut rest)),
        })
    }
}
