//! An error's exit code, by its type: input that breaks a rule is 2 ([`Exit::BadInput`]),
//! anything else 1. Each library has one error type per kind of bad input; they are listed
//! here once.

use runtime::Exit;

/// The exit code of a command that failed with `e`: 2 when any error in its chain is one of
/// the input errors, else 1.
pub fn of_error(e: &anyhow::Error) -> Exit {
    let bad_input = e.chain().any(|c| {
        c.is::<common::scenario::ScenarioError>()
            || c.is::<common::control::GainError>()
            || c.is::<common::design::ObjectiveError>()
            || c.is::<common::design::SpaceError>()
            || c.is::<common::campaign::CampaignError>()
            || c.is::<runtime::LoadError>()
            || c.is::<runtime::ReadError>()
            || c.is::<record::ReadError>()
            || c.is::<observe::BadInput>()
            || c.is::<lab::sweep::InputError>()
    });
    if bad_input {
        Exit::BadInput
    } else {
        Exit::Failed
    }
}
