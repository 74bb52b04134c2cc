//! The interaction history the if-then logic conditions on (paper §3.1.3): the
//! current and previous cameras of conversation, the features already discussed
//! per camera, and where the customer and shopkeeper stand.

use crate::shop::{Attribute, CAMERAS};
use crate::sim::action::{Location, SpatialFormation, StateTarget};

/// What the simulator remembers of one interaction so far.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Memory {
    /// The camera being talked about (0-based row).
    pub current_camera: Option<usize>,
    /// Cameras talked about so far, in order.
    pub previous_cameras: Vec<usize>,
    /// Per camera, the attributes asked, answered or introduced (bit = column index).
    discussed: [u16; CAMERAS],
    /// Whether the customer has said what camera they are looking for.
    pub needs_told: bool,
    /// Whether the shopkeeper has greeted the customer at the current stop.
    pub greeted_here: bool,
    pub customer: Location,
    pub shopkeeper: Location,
    pub formation: SpatialFormation,
    pub target: StateTarget,
}

impl Default for Memory {
    /// The start of every interaction: the customer at the door, the shopkeeper
    /// waiting at the service counter (§3.1.2).
    fn default() -> Memory {
        Memory {
            current_camera: None,
            previous_cameras: Vec::new(),
            discussed: [0; CAMERAS],
            needs_told: false,
            greeted_here: false,
            customer: Location::Door,
            shopkeeper: Location::ServiceCounter,
            formation: SpatialFormation::Waiting,
            target: StateTarget::None,
        }
    }
}

impl Memory {
    /// Whether an attribute of a camera has come up in the conversation.
    pub fn discussed(&self, camera: usize, attribute: Attribute) -> bool {
        self.discussed[camera] & (1 << attribute.index()) != 0
    }

    /// Records that an attribute of a camera has come up.
    pub fn discuss(&mut self, camera: usize, attribute: Attribute) {
        self.discussed[camera] |= 1 << attribute.index();
    }

    /// Whether the camera has been introduced (its name has come up).
    pub fn introduced(&self, camera: usize) -> bool {
        self.discussed(camera, Attribute::CameraName)
    }

    /// Whether the camera has been talked about at all.
    pub fn talked_about(&self, camera: usize) -> bool {
        self.previous_cameras.contains(&camera)
    }

    /// Makes `camera` the camera of conversation.
    pub fn talk_about(&mut self, camera: usize) {
        self.current_camera = Some(camera);
        if !self.previous_cameras.contains(&camera) {
            self.previous_cameras.push(camera);
        }
    }

    /// The camera the customer stands at, if any.
    pub fn customer_camera(&self) -> Option<usize> {
        self.customer.as_camera()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remembers_features_per_camera() {
        let mut m = Memory::default();
        assert_eq!((m.customer, m.shopkeeper), (Location::Door, Location::ServiceCounter));
        m.discuss(1, Attribute::Price);
        assert!(m.discussed(1, Attribute::Price));
        assert!(!m.discussed(0, Attribute::Price));
        assert!(!m.introduced(1));
        m.discuss(1, Attribute::CameraName);
        assert!(m.introduced(1));
        m.talk_about(2);
        m.talk_about(2);
        assert_eq!(m.previous_cameras, [2]);
        assert!(m.talked_about(2) && !m.talked_about(0));
    }
}
