//! modelDescription.xml for FMI 2.0 and FMI 3.0 co-simulation, both written from a
//! model's table ([`Model::VARIABLES`]) and start values.

use crate::model::Model;
use crate::variables::{Causality, Type, Value, Variability, Variable, UNITS};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Shortest text that reads back as the same f64.
fn real(v: f64) -> String {
    format!("{v:?}")
}

fn causality<F>(v: &Variable<F>) -> &'static str {
    match v.causality {
        Causality::Independent => "independent",
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability<F>(v: &Variable<F>) -> &'static str {
    match v.variability {
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn range<F>(v: &Variable<F>) -> String {
    let mut s = String::new();
    if let Some(m) = v.min {
        s += &format!(" min=\"{}\"", if v.ty == Type::Integer { format!("{}", m as i64) } else { real(m) });
    }
    if let Some(m) = v.max {
        s += &format!(" max=\"{}\"", if v.ty == Type::Integer { format!("{}", m as i64) } else { real(m) });
    }
    s
}

fn start_text(s: &Value) -> String {
    match s {
        Value::Real(r) => real(*r),
        Value::Integer(i) => i.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::String(t) => esc(t),
    }
}

fn units(out: &mut String) {
    out.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s]) in UNITS {
        let mut base = String::new();
        for (sym, e) in [("kg", kg), ("m", m), ("s", s)] {
            if *e != 0 {
                base += &format!(" {sym}=\"{e}\"");
            }
        }
        out.push_str(&format!("    <Unit name=\"{}\"><BaseUnit{base}/></Unit>\n", esc(name)));
    }
    out.push_str("  </UnitDefinitions>\n");
}

fn header<M: Model>(fmi_version: &str, token_attr: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"{fmi_version}\" modelName=\"{}\" \
{token_attr}=\"{}\" description=\"{}\" generationTool=\"qlmpvic {}\" variableNamingConvention=\"flat\">\n",
        esc(M::INFO.name),
        M::token(),
        esc(M::INFO.description),
        env!("CARGO_PKG_VERSION")
    )
}

fn experiment<M: Model>() -> String {
    // The stepSize is a suggestion only: doStep accepts any communication step.
    format!("  <DefaultExperiment startTime=\"0.0\" stopTime=\"{}\" stepSize=\"{}\"/>\n", real(M::INFO.stop_time), real(M::INFO.step_size))
}

/// Outputs are computed at initialisation; FMI 2 calls them initial="calculated".
fn is_output<F>(v: &Variable<F>) -> bool {
    v.causality == Causality::Output
}

/// Outputs are calculated and time is independent: neither has a start value.
fn has_start<F>(v: &Variable<F>) -> bool {
    !is_output(v) && v.causality != Causality::Independent
}

/// Everything before ModelVariables: root element, CoSimulation (common attributes
/// plus `cs_attributes`), units, log categories, default experiment.
fn preamble<M: Model>(version: &str, token_attr: &str, cs_attributes: &str) -> String {
    let mut s = header::<M>(version, token_attr);
    s.push_str(&format!(
        "  <CoSimulation modelIdentifier=\"{}\" canHandleVariableCommunicationStepSize=\"true\" \
canBeInstantiatedOnlyOncePerProcess=\"false\" {cs_attributes}/>\n",
        M::INFO.identifier
    ));
    units(&mut s);
    s.push_str("  <LogCategories>\n");
    for c in crate::instance::LOG_CATEGORIES {
        s.push_str(&format!("    <Category name=\"{c}\"/>\n"));
    }
    s.push_str("  </LogCategories>\n");
    s.push_str(&experiment::<M>());
    s.push_str("  <ModelVariables>\n");
    s
}

/// The FMI 2.0 co-simulation model description.
pub fn fmi2<M: Model>() -> String {
    let mut s = preamble::<M>(
        "2.0",
        "guid",
        "canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" canNotUseMemoryManagementFunctions=\"true\" \
canInterpolateInputs=\"false\" canRunAsynchronuously=\"false\"",
    );
    let starts = M::start_values().values;
    // FMI 2 allows time to stay implicit, and the FMI Library rejects an independent
    // variable without a start value (which FMI 2 forbids it to have): time is left out.
    let listed: Vec<(&Variable<M::Field>, &Value)> = M::VARIABLES.iter().zip(&starts).filter(|(v, _)| v.causality != Causality::Independent).collect();
    for (i, &(v, start)) in listed.iter().enumerate() {
        let initial = if is_output(v) { " initial=\"calculated\"" } else { "" };
        s.push_str(&format!(
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"{initial}>\n",
            i + 1,
            esc(v.name),
            v.vr,
            esc(v.description),
            causality(v),
            variability(v)
        ));
        let tag = match v.ty {
            Type::Real => "Real",
            Type::Integer => "Integer",
            Type::Boolean => "Boolean",
            Type::String => "String",
        };
        let unit = if v.unit.is_empty() { String::new() } else { format!(" unit=\"{}\"", esc(v.unit)) };
        let start = if has_start(v) { format!(" start=\"{}\"", start_text(start)) } else { String::new() };
        s.push_str(&format!("      <{tag}{unit}{}{start}/>\n    </ScalarVariable>\n", range(v)));
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outputs: Vec<usize> = (0..listed.len()).filter(|&i| is_output(listed[i].0)).collect();
    for i in &outputs {
        s.push_str(&format!("      <Unknown index=\"{}\"/>\n", i + 1));
    }
    s.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outputs {
        s.push_str(&format!("      <Unknown index=\"{}\"/>\n", i + 1));
    }
    s.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    s
}

/// The FMI 3.0 co-simulation model description.
pub fn fmi3<M: Model>() -> String {
    let mut s = preamble::<M>(
        "3.0",
        "instantiationToken",
        "canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" hasEventMode=\"false\" \
providesIntermediateUpdate=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\"",
    );
    let starts = M::start_values().values;
    for (v, start) in M::VARIABLES.iter().zip(&starts) {
        let tag = match v.ty {
            Type::Real => "Float64",
            Type::Integer => "Int32",
            Type::Boolean => "Boolean",
            Type::String => "String",
        };
        let unit = if v.unit.is_empty() || v.ty != Type::Real { String::new() } else { format!(" unit=\"{}\"", esc(v.unit)) };
        let head = format!(
            "    <{tag} name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"{unit}{}",
            esc(v.name),
            v.vr,
            esc(v.description),
            causality(v),
            variability(v),
            range(v)
        );
        if is_output(v) {
            s.push_str(&format!("{head} initial=\"calculated\"/>\n"));
        } else if !has_start(v) {
            s.push_str(&format!("{head}/>\n"));
        } else if v.ty == Type::String {
            s.push_str(&format!("{head}>\n      <Start value=\"{}\"/>\n    </{tag}>\n", start_text(start)));
        } else {
            s.push_str(&format!("{head} start=\"{}\"/>\n", start_text(start)));
        }
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    for v in M::VARIABLES.iter().filter(|v| is_output(v)) {
        s.push_str(&format!("    <Output valueReference=\"{}\"/>\n", v.vr));
    }
    for v in M::VARIABLES.iter().filter(|v| is_output(v)) {
        s.push_str(&format!("    <InitialUnknown valueReference=\"{}\"/>\n", v.vr));
    }
    s.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::Controller;
    use crate::lab::LabPlantModel;

    fn lists_every_variable<M: Model>() {
        let (two, three) = (fmi2::<M>(), fmi3::<M>());
        for v in M::VARIABLES {
            let needle = format!("name=\"{}\" valueReference=\"{}\"", v.name, v.vr);
            let in_two = v.causality != Causality::Independent;
            assert!(two.contains(&needle) == in_two && three.contains(&needle), "{}", v.name);
        }
        assert!(two.contains(&format!("guid=\"{}\"", M::token())));
        assert!(three.contains(&format!("instantiationToken=\"{}\"", M::token())));
        assert!(two.contains(&format!("modelIdentifier=\"{}\"", M::INFO.identifier)));
        let independent = M::VARIABLES.iter().filter(|v| v.causality == Causality::Independent).count();
        assert_eq!(two.matches("<ScalarVariable").count(), M::VARIABLES.len() - independent);
    }

    #[test]
    fn both_descriptions_list_every_variable_with_the_same_references() {
        lists_every_variable::<Controller>();
        lists_every_variable::<LabPlantModel>();
        let (two, three) = (fmi2::<Controller>(), fmi3::<Controller>());
        assert!(two.contains("start=\"0.001\""), "f32 parameters as their shortest decimal");
        assert!(three.contains("<Start value=\"qlmpvic.weights\"/>"));
        assert_ne!(Controller::token(), LabPlantModel::token());
    }
}
