//! The simulated shop's vocabulary (paper Table 1 and §4.2.1): who acts, which
//! action, where everyone stands and how the shopkeeper stands to the customer.
//! Every later stage (vectorisation, networks, judge, workbench) uses these types.
//!
//! Each enum has a stable text code: the authors' codes (`C_QUESTION_ABOUT_FEATURE`,
//! `SERVICE_COUNTER`, …) so their files read with the same types, except that
//! *present object* is written `PRESENT_OBJECT` (the authors' `PRESENT_X` is
//! accepted when reading). `ALL` lists the variants in one-hot order.

/// A text that is not the code of any variant of the named enum.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} {code:?}")]
pub struct UnknownCode {
    pub kind: &'static str,
    pub code: String,
}

/// Defines a fieldless enum with a text code (plus optional aliases accepted
/// when parsing), a human label, `ALL`, `index`, `Display`, `FromStr` and serde.
macro_rules! coded_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident ($kind:literal) {
            $( $(#[$vmeta:meta])* $variant:ident => $code:literal $(| $alias:literal)*, $label:literal; )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum $name {
            $( $(#[$vmeta])* $variant, )+
        }

        impl $name {
            /// Every variant, in one-hot order (`ALL[x.index()] == x`).
            pub const ALL: &'static [$name] = &[$( $name::$variant, )+];

            /// Position in [`Self::ALL`], the one-hot index.
            pub fn index(self) -> usize {
                self as usize
            }

            /// The stable text code used in files.
            pub fn code(self) -> &'static str {
                match self {
                    $( $name::$variant => $code, )+
                }
            }

            /// The paper's name, for people.
            pub fn label(self) -> &'static str {
                match self {
                    $( $name::$variant => $label, )+
                }
            }

            /// The variant with this code (or an accepted alias).
            pub fn from_code(code: &str) -> Option<$name> {
                match code {
                    $( $code $(| $alias)* => Some($name::$variant), )+
                    _ => None,
                }
            }
        }

        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.code())
            }
        }

        impl ::std::str::FromStr for $name {
            type Err = $crate::sim::action::UnknownCode;

            fn from_str(code: &str) -> Result<Self, $crate::sim::action::UnknownCode> {
                $name::from_code(code)
                    .ok_or_else(|| $crate::sim::action::UnknownCode { kind: $kind, code: code.to_owned() })
            }
        }

        impl ::serde::Serialize for $name {
            fn serialize<S: ::serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.code())
            }
        }

        impl<'de> ::serde::Deserialize<'de> for $name {
            fn deserialize<D: ::serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let code = <String as ::serde::Deserialize>::deserialize(deserializer)?;
                code.parse().map_err(::serde::de::Error::custom)
            }
        }
    };
}
pub(crate) use coded_enum;

coded_enum! {
    /// Who performs an action.
    pub enum Actor ("actor") {
        Customer => "customer", "customer";
        Shopkeeper => "shopkeeper", "shopkeeper";
    }
}

coded_enum! {
    /// The customer's actions of Table 1.
    pub enum CustomerAction ("customer action") {
        Enters => "C_ENTERS", "ENTERS";
        Greets => "C_GREETS", "GREETS";
        WalksToCamera => "C_WALKS_TO_CAMERA", "WALKS TO CAMERA";
        LookingForACamera => "C_LOOKING_FOR_A_CAMERA", "LOOKING FOR A CAMERA";
        ExaminesCamera => "C_EXAMINES_CAMERA", "EXAMINES CAMERA";
        Leaves => "C_LEAVES", "LEAVES";
        QuestionAboutFeature => "C_QUESTION_ABOUT_FEATURE", "QUESTION ABOUT FEATURE";
        SilentOrBackchannel => "C_SILENT_OR_BACKCHANNEL", "SILENT OR BACKCHANNEL";
        ThankYou => "C_THANK_YOU", "THANK YOU";
    }
}

coded_enum! {
    /// The shopkeeper's actions of Table 1.
    pub enum ShopkeeperAction ("shopkeeper action") {
        None => "S_NONE", "NONE";
        Greets => "S_GREETS", "GREETS";
        ReturnsToCounter => "S_RETURNS_TO_COUNTER", "RETURNS TO COUNTER";
        LetMeKnowIfYouNeedHelp => "S_LET_ME_KNOW_IF_YOU_NEED_HELP", "LET ME KNOW IF YOU NEED HELP";
        AnswersQuestionAboutFeature => "S_ANSWERS_QUESTION_ABOUT_FEATURE", "ANSWERS QUESTION ABOUT FEATURE";
        IntroducesFeature => "S_INTRODUCES_FEATURE", "INTRODUCES FEATURE";
        IntroducesCamera => "S_INTRODUCES_CAMERA", "INTRODUCES CAMERA";
        NotSure => "S_NOT_SURE", "NOT SURE";
    }
}

coded_enum! {
    /// The six typical stopping locations (§4.2.1), in the paper's one-hot order.
    pub enum Location ("location") {
        Door => "DOOR", "door";
        Middle => "MIDDLE", "middle";
        ServiceCounter => "SERVICE_COUNTER", "service counter";
        Camera1 => "CAMERA_1", "camera 1";
        Camera2 => "CAMERA_2", "camera 2";
        Camera3 => "CAMERA_3", "camera 3";
    }
}

coded_enum! {
    /// The shopkeeper's proxemics formation towards the customer (§4.2.2).
    pub enum SpatialFormation ("spatial formation") {
        None => "NONE", "none";
        Waiting => "WAITING", "waiting";
        FaceToFace => "FACE_TO_FACE", "face-to-face";
        PresentObject => "PRESENT_OBJECT" | "PRESENT_X", "present object";
    }
}

coded_enum! {
    /// The object of a *present object* formation (§4.2.2).
    pub enum StateTarget ("state target") {
        None => "NONE", "none";
        Camera1 => "CAMERA_1", "camera 1";
        Camera2 => "CAMERA_2", "camera 2";
        Camera3 => "CAMERA_3", "camera 3";
    }
}

impl CustomerAction {
    /// Whether the action comes with speech (the others are movements).
    pub fn speaks(self) -> bool {
        !matches!(
            self,
            CustomerAction::Enters
                | CustomerAction::WalksToCamera
                | CustomerAction::ExaminesCamera
                | CustomerAction::Leaves
        )
    }
}

impl ShopkeeperAction {
    /// Whether the action comes with speech (`NONE` and `RETURNS TO COUNTER` do not).
    pub fn speaks(self) -> bool {
        !matches!(self, ShopkeeperAction::None | ShopkeeperAction::ReturnsToCounter)
    }

    /// Whether the action gives the customer database information: the paper's
    /// *provides information* subset of §5.3.
    pub fn provides_information(self) -> bool {
        matches!(
            self,
            ShopkeeperAction::AnswersQuestionAboutFeature
                | ShopkeeperAction::IntroducesFeature
                | ShopkeeperAction::IntroducesCamera
        )
    }
}

impl Location {
    /// The location in front of camera row `camera` (0-based).
    pub fn camera(camera: usize) -> Option<Location> {
        [Location::Camera1, Location::Camera2, Location::Camera3].get(camera).copied()
    }

    /// The camera row (0-based) this location is in front of, if any.
    pub fn as_camera(self) -> Option<usize> {
        match self {
            Location::Camera1 => Some(0),
            Location::Camera2 => Some(1),
            Location::Camera3 => Some(2),
            _ => None,
        }
    }
}

impl StateTarget {
    /// The target that presents camera row `camera` (0-based).
    pub fn camera(camera: usize) -> Option<StateTarget> {
        [StateTarget::Camera1, StateTarget::Camera2, StateTarget::Camera3].get(camera).copied()
    }

    /// The camera row (0-based) being presented, if any.
    pub fn as_camera(self) -> Option<usize> {
        match self {
            StateTarget::Camera1 => Some(0),
            StateTarget::Camera2 => Some(1),
            StateTarget::Camera3 => Some(2),
            StateTarget::None => None,
        }
    }
}

/// The code of camera row `camera` (0-based) in interaction files: `CAMERA_1` ….
pub fn camera_code(camera: usize) -> String {
    format!("CAMERA_{}", camera + 1)
}

/// The camera row (0-based) of a `CAMERA_k` code, for `k` in 1..=3.
pub fn parse_camera_code(code: &str) -> Option<usize> {
    let k: usize = code.strip_prefix("CAMERA_")?.parse().ok()?;
    (1..=crate::shop::CAMERAS).contains(&k).then(|| k - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_index_matches_all() {
        for (i, a) in CustomerAction::ALL.iter().enumerate() {
            assert_eq!(a.index(), i);
            assert_eq!(a.code().parse::<CustomerAction>(), Ok(*a));
        }
        for a in ShopkeeperAction::ALL {
            assert_eq!(ShopkeeperAction::from_code(a.code()), Some(*a));
        }
        assert_eq!(Location::ALL.len(), 6);
        assert_eq!(SpatialFormation::ALL.len(), 4);
        assert_eq!(StateTarget::ALL.len(), 4);
    }

    #[test]
    fn authors_present_x_is_accepted_but_not_written() {
        assert_eq!("PRESENT_X".parse(), Ok(SpatialFormation::PresentObject));
        assert_eq!(SpatialFormation::PresentObject.to_string(), "PRESENT_OBJECT");
        let json = serde_json::to_string(&SpatialFormation::PresentObject).unwrap();
        assert_eq!(json, "\"PRESENT_OBJECT\"");
        let back: SpatialFormation = serde_json::from_str("\"PRESENT_X\"").unwrap();
        assert_eq!(back, SpatialFormation::PresentObject);
    }

    #[test]
    fn unknown_codes_are_named() {
        let err = "C_DANCES".parse::<CustomerAction>().unwrap_err();
        assert_eq!(err.to_string(), "unknown customer action \"C_DANCES\"");
    }

    #[test]
    fn cameras_map_to_locations_targets_and_codes() {
        for camera in 0..3 {
            assert_eq!(Location::camera(camera).and_then(Location::as_camera), Some(camera));
            assert_eq!(StateTarget::camera(camera).and_then(StateTarget::as_camera), Some(camera));
            assert_eq!(parse_camera_code(&camera_code(camera)), Some(camera));
        }
        assert_eq!(Location::camera(3), None);
        assert_eq!(parse_camera_code("CAMERA_4"), None);
        assert_eq!(parse_camera_code("CAMERA_0"), None);
        assert!(ShopkeeperAction::IntroducesCamera.provides_information());
        assert!(!ShopkeeperAction::NotSure.provides_information());
        assert!(!CustomerAction::WalksToCamera.speaks());
    }
}
