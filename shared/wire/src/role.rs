//! Which process of the stack: the plant, the controller or the supervisor.

use contract::codes::variant_array;
use strum::{EnumCount, VariantArray};

/// The processes of the stack. Events name the process they concern by its role (see
/// [`crate::Event`]) and the IPC layer names every port a process creates after it, so that
/// peers can be found in the services' dynamic configuration: the discriminant is its code on
/// the wire, the lower-case name that of its node and ports.
#[repr(u32)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    num_enum::TryFromPrimitive,
    num_enum::IntoPrimitive,
    strum::VariantArray,
    strum::EnumCount,
    strum::IntoStaticStr,
    strum::EnumString,
    strum::Display,
)]
#[strum(serialize_all = "lowercase")]
pub enum Role {
    /// The plant: integrates the dynamics and is the loop's clock.
    Plant = 0,
    /// The controller: answers each state sample with a torque sample.
    Controller = 1,
    /// The supervisor: launches, watches, records; never on the critical path.
    Supervisor = 2,
}

impl Role {
    pub const ALL: [Role; Role::COUNT] = variant_array(Role::VARIANTS);

    /// Lower-case name, used for node and port names.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}
