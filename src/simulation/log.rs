//! The tick log as CSV: one row per tick, every field of [`TickOutput`].
//!
//! | column | meaning |
//! |---|---|
//! | `t_s` | time since start, seconds |
//! | `tick` | tick number |
//! | `input_valid` | `1` when the HIP was finite, else `0` (command held, force zero) |
//! | `hip_device_x/y/z` | HIP, device frame, metres |
//! | `hip_robot_x/y/z` | HIP, robot frame (`arm_link_0`), metres |
//! | `proxy_robot_x/y/z` | proxy, robot frame, metres |
//! | `force_x/y/z` | force sent to the device, device frame, newtons |
//! | `force_scale` | start-up gate and ramp, 0 to 1 |
//! | `theta1..theta4` | joint command, paper convention, radians |
//! | `q1..q5` | joint command, youbot_driver convention, radians |
//! | `state` | `free`, `contact` or `penetrating` |
//! | `active` | limit surfaces in contact, `+`-separated, `-` for none |
//! | `penetration_m` | HIP depth beyond the proxy along the normal, metres |
//! | `dtheta1..dtheta4` | joint command's velocity, paper convention, radians per second |
//! | `dq1..dq5` | the same in the youbot_driver convention (`dq5` is 0: A5 is fixed) |
//! | `lag_m` | how far the arm at the command lags the proxy's configuration, robot frame, metres |

use std::io::Write;

use crate::haptics::TickOutput;

/// The header row.
pub const TICK_COLUMNS: &str = "t_s,tick,input_valid,hip_device_x,hip_device_y,hip_device_z,\
hip_robot_x,hip_robot_y,hip_robot_z,proxy_robot_x,proxy_robot_y,proxy_robot_z,\
force_x,force_y,force_z,force_scale,theta1,theta2,theta3,theta4,q1,q2,q3,q4,q5,\
state,active,penetration_m,dtheta1,dtheta2,dtheta3,dtheta4,dq1,dq2,dq3,dq4,dq5,lag_m";

/// Write `ticks` as CSV with the header row, time from `period_s`.
pub fn write_ticks_csv(
    out: &mut dyn Write,
    ticks: &[TickOutput],
    period_s: f64,
) -> std::io::Result<()> {
    writeln!(out, "{TICK_COLUMNS}")?;
    for t in ticks {
        let v = |p: &nalgebra::Point3<f64>| format!("{:.9},{:.9},{:.9}", p.x, p.y, p.z);
        let c = t.command.theta_rad;
        let d = t.command_driver.q_rad;
        let w = t.command_velocity_rad_s;
        let dq = t.command_driver_velocity_rad_s;
        writeln!(
            out,
            "{:.3},{},{},{},{},{},{:.6},{:.6},{:.6},{:.4},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},{},{:.9},\
             {:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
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
            c[0],
            c[1],
            c[2],
            c[3],
            d[0],
            d[1],
            d[2],
            d[3],
            d[4],
            t.state.name(),
            t.active.to_label(),
            t.penetration_m,
            w[0],
            w[1],
            w[2],
            w[3],
            dq[0],
            dq[1],
            dq[2],
            dq[3],
            dq[4],
            t.lag_m
        )?;
    }
    Ok(())
}
