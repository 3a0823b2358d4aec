//! `tuner fuzzy-eval`: the IT2 fuzzy scheduler's inference for one pair of errors, as JSON.

use controller::fuzzy::It2FuzzyScheduler;

/// `tuner fuzzy-eval`, resolved.
#[derive(Debug, Clone)]
pub struct FuzzyEvalRequest {
    /// Linear velocity error e_v (m/s), finite.
    pub e_v: f64,
    /// Steering velocity error e_ψ̇ (rad/s), finite.
    pub e_psi_dot: f64,
    pub scheduler: It2FuzzyScheduler,
}

pub fn run(request: &FuzzyEvalRequest) -> anyhow::Result<i32> {
    let eval = request
        .scheduler
        .evaluate_detailed(request.e_v, request.e_psi_dot);
    let doc = serde_json::json!({
        "firing": eval.firing,
        "consequents": eval.consequents,
        "k1": eval.outputs.k1,
        "k2": eval.outputs.k2,
        "t1": eval.outputs.t1,
        "t2": eval.outputs.t2,
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(0)
}
