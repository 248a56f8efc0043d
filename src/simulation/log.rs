//! The tick log as CSV: one row per tick, every field of [`TickOutput`].
//!
//! | column | meaning |
//! |---|---|
//! | `t_s` | time since start, seconds |
//! | `tick` | tick number |
//! | `input_valid` | `1` when the HIP was finite, else `0` (command held, force zero) |
//! | `hip_device_x/y/z` | HIP, device frame, metres |
//! | `hip_robot_x/y/z` | HIP, robot frame (the arm's root link), metres |
//! | `proxy_robot_x/y/z` | proxy, robot frame, metres |
//! | `force_x/y/z` | force sent to the device, device frame, newtons |
//! | `force_scale` | start-up gate and ramp, 0 to 1 |
//! | `q_<joint>` ... | joint command, every moving joint of the chain by URDF name, radians (the arm's [`joint_columns`](crate::arm::ArmModel::joint_columns); the youBot adds `theta1..theta4`, paper convention) |
//! | `state` | `free`, `contact` or `penetrating` |
//! | `active` | limit surfaces in contact by label, `+`-separated, `-` for none |
//! | `penetration_m` | HIP depth beyond the proxy along the normal, metres |
//! | `dq_<joint>` ... | the joint command's velocity, the same columns with `d` in front, radians per second |
//! | `lag_m` | how far the arm at the command lags the proxy's configuration, robot frame, metres |

use std::io::Write;

use crate::arm::ArmModel;
use crate::haptics::TickOutput;

/// The columns before the joint command.
pub const TICK_COLUMNS_HEAD: &str = "t_s,tick,input_valid,hip_device_x,hip_device_y,hip_device_z,\
hip_robot_x,hip_robot_y,hip_robot_z,proxy_robot_x,proxy_robot_y,proxy_robot_z,\
force_x,force_y,force_z,force_scale";

/// The header row of `arm`'s tick log.
pub fn tick_columns<A: ArmModel + ?Sized>(arm: &A) -> String {
    let names: Vec<&str> = arm
        .joint_columns()
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    let rates: Vec<String> = names.iter().map(|n| format!("d{n}")).collect();
    format!(
        "{TICK_COLUMNS_HEAD},{},state,active,penetration_m,{},lag_m",
        names.join(","),
        rates.join(",")
    )
}

/// The columns of [`TICK_COLUMNS_HEAD`] of one tick (no line end): every tick log starts
/// its rows with them, the whole arm's too.
pub(crate) fn write_head(
    out: &mut dyn Write,
    t: &TickOutput,
    period_s: f64,
) -> std::io::Result<()> {
    let v = |p: &nalgebra::Point3<f64>| format!("{:.9},{:.9},{:.9}", p.x, p.y, p.z);
    write!(
        out,
        "{:.3},{},{},{},{},{},{:.6},{:.6},{:.6},{:.4}",
        t.tick as f64 * period_s,
        t.tick,
        u8::from(t.input_valid),
        v(&t.hip_in_device),
        v(&t.hip_in_robot),
        v(&t.proxy_in_robot),
        t.force_in_device_n.x,
        t.force_in_device_n.y,
        t.force_in_device_n.z,
        t.force_scale,
    )
}

/// Write `ticks` of `arm` as CSV with the header row, time from `period_s`.
pub fn write_ticks_csv<A: ArmModel + ?Sized>(
    out: &mut dyn Write,
    arm: &A,
    ticks: &[TickOutput],
    period_s: f64,
) -> std::io::Result<()> {
    writeln!(out, "{}", tick_columns(arm))?;
    let columns = arm.joint_columns();
    let table = arm.surfaces();
    for t in ticks {
        let q = t.command.actuated();
        let w = t.command_velocity_rad_s;
        write_head(out, t, period_s)?;
        for c in columns {
            write!(out, ",{:.9}", c.value.eval(&q))?;
        }
        write!(
            out,
            ",{},{},{:.9}",
            t.state.name(),
            table.set_label(t.active),
            t.penetration_m
        )?;
        for c in columns {
            let rate: f64 = (0..3).map(|k| c.value.coefficients[k] * w[k]).sum();
            write!(out, ",{rate:.9}")?;
        }
        writeln!(out, ",{:.9}", t.lag_m)?;
    }
    Ok(())
}
