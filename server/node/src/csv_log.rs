//! The `--csv` log: one row per control step.

use std::io::Write;

use quadzen_sim::StepRecord;

/// Column names, in order.
pub const HEADER: &str = "t,px,py,pz,px_ref,py_ref,pz_ref,vx,vy,vz,vx_ref,vy_ref,vz_ref,qw,qx,qy,qz,wx,wy,wz,wx_des,wy_des,wz_des,c_cmd,c,f0,f1,f2,f3,e_p";

/// Writes one record as a CSV row with full float precision.
pub fn write_row(out: &mut impl Write, r: &StepRecord) -> std::io::Result<()> {
    let q = r.q.quaternion();
    let vals = [
        r.t,
        r.p.x,
        r.p.y,
        r.p.z,
        r.p_ref.x,
        r.p_ref.y,
        r.p_ref.z,
        r.v.x,
        r.v.y,
        r.v.z,
        r.v_ref.x,
        r.v_ref.y,
        r.v_ref.z,
        q.w,
        q.i,
        q.j,
        q.k,
        r.w.x,
        r.w.y,
        r.w.z,
        r.command.w_des.x,
        r.command.w_des.y,
        r.command.w_des.z,
        r.command.c_cmd,
        r.c,
        r.rotor_thrust[0],
        r.rotor_thrust[1],
        r.rotor_thrust[2],
        r.rotor_thrust[3],
        r.e_p,
    ];
    let mut first = true;
    for v in vals {
        if !first {
            out.write_all(b",")?;
        }
        first = false;
        write!(out, "{v}")?;
    }
    out.write_all(b"\n")
}
