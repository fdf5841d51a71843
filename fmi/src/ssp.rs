//! SystemStructure.ssd files (SSP 1.0) that wire the controller FMU to a plant FMU:
//! the plant's measured [x, xdot, f_h] into the controller, the controller's
//! [setpoint, damping_ratio] into the plant, parameters bound inline. `qlmpvic fmu`
//! packs them with their FMUs under resources/ as lab-loop.ssp and panda-lift-loop.ssp.

use qlmpvic_sim::lab::LabScene;

use crate::controller::Controller;
use crate::lab::LabPlantModel;
use crate::model::Model;
use crate::panda::PandaPlantModel;
use crate::variables::{Causality, Type};

/// A parameter value bound in the SSD.
#[derive(Clone, Debug, PartialEq)]
pub enum Binding {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
}

/// One component: instance name, FMU file under resources/, connectors and bindings.
struct Component<'a> {
    name: &'a str,
    source: String,
    connectors: Vec<(&'static str, &'static str, Type)>,
    bindings: Vec<(&'a str, Binding)>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn type_tag(t: Type) -> &'static str {
    match t {
        Type::Real => "Real",
        Type::Integer => "Integer",
        Type::Boolean => "Boolean",
        Type::String => "String",
    }
}

/// The connectors of model `M` named in `names`, with their kind and type from its table.
fn connectors<M: Model>(names: &[&'static str]) -> Vec<(&'static str, &'static str, Type)> {
    names
        .iter()
        .map(|n| {
            let v = M::VARIABLES.iter().find(|v| v.name == *n).expect("a connector of the model");
            let kind = match v.causality {
                Causality::Input => "input",
                Causality::Output => "output",
                _ => "parameter",
            };
            (v.name, kind, v.ty)
        })
        .collect()
}

fn component(out: &mut String, c: &Component) {
    out.push_str(&format!("      <ssd:Component name=\"{}\" type=\"application/x-fmu-sharedlibrary\" source=\"resources/{}\">\n", esc(c.name), esc(&c.source)));
    out.push_str("        <ssd:Connectors>\n");
    for (name, kind, ty) in &c.connectors {
        out.push_str(&format!("          <ssd:Connector name=\"{name}\" kind=\"{kind}\"><ssc:{}/></ssd:Connector>\n", type_tag(*ty)));
    }
    out.push_str("        </ssd:Connectors>\n");
    out.push_str("        <ssd:ParameterBindings>\n          <ssd:ParameterBinding>\n            <ssd:ParameterValues>\n");
    out.push_str(&format!("              <ssv:ParameterSet version=\"1.0\" name=\"{}-parameters\">\n                <ssv:Parameters>\n", esc(c.name)));
    for (name, b) in &c.bindings {
        let (tag, value) = match b {
            Binding::Real(r) => ("Real", format!("{r:?}")),
            Binding::Integer(i) => ("Integer", i.to_string()),
            Binding::Boolean(v) => ("Boolean", v.to_string()),
            Binding::String(s) => ("String", esc(s)),
        };
        out.push_str(&format!("                  <ssv:Parameter name=\"{}\"><ssv:{tag} value=\"{value}\"/></ssv:Parameter>\n", esc(name)));
    }
    out.push_str("                </ssv:Parameters>\n              </ssv:ParameterSet>\n            </ssd:ParameterValues>\n          </ssd:ParameterBinding>\n        </ssd:ParameterBindings>\n");
    out.push_str("      </ssd:Component>\n");
}

/// A loop of the controller FMU around a plant FMU (both tables have the plant's
/// outputs x, xdot, f_h and the controller's setpoint, damping_ratio).
fn closed_loop<P: Model>(name: &str, description: &str, controller: Component, plant: Component) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssd:SystemStructureDescription \
xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" \
xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" \
xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" ",
    );
    s.push_str(&format!("name=\"{name}\" generationTool=\"qlmpvic\">\n  <ssd:System name=\"{name}\" description=\"{}\">\n", esc(description)));
    s.push_str("    <ssd:Elements>\n");
    component(&mut s, &controller);
    component(&mut s, &plant);
    s.push_str("    </ssd:Elements>\n    <ssd:Connections>\n");
    let links = [
        ("plant", "x", "controller", "x"),
        ("plant", "xdot", "controller", "xdot"),
        ("plant", "f_h", "controller", "f_h"),
        ("controller", "setpoint", "plant", "setpoint"),
        ("controller", "damping_ratio", "plant", "damping_ratio"),
    ];
    for (a, ac, b, bc) in links {
        s.push_str(&format!("      <ssd:Connection startElement=\"{a}\" startConnector=\"{ac}\" endElement=\"{b}\" endConnector=\"{bc}\"/>\n"));
    }
    s.push_str("    </ssd:Connections>\n  </ssd:System>\n");
    s.push_str(&format!("  <ssd:DefaultExperiment startTime=\"0.0\" stopTime=\"{:?}\"/>\n", P::INFO.stop_time));
    s.push_str("</ssd:SystemStructureDescription>\n");
    s
}

/// The controller component: Q-LMPVIC learning online from its shipped weights, the
/// setpoint bounded by `bounds` [m].
fn controller(source: &str, bounds: (f64, f64), seed: i64) -> Component<'static> {
    Component {
        name: "controller",
        source: source.to_string(),
        connectors: connectors::<Controller>(&["x", "xdot", "f_h", "setpoint", "damping_ratio"]),
        bindings: vec![
            ("control_period", Binding::Real(qlmpvic_control::QlmpcConfig::default().base.control_period)),
            ("setpoint_min", Binding::Real(bounds.0)),
            ("setpoint_max", Binding::Real(bounds.1)),
            ("seed", Binding::Integer(seed)),
            ("learning", Binding::Boolean(true)),
        ],
    }
}

/// The plant component of model `P` on scene `scene`.
fn plant<P: Model>(source: &str, scene: &str, seed: i64) -> Component<'static> {
    Component {
        name: "plant",
        source: source.to_string(),
        connectors: connectors::<P>(&["setpoint", "damping_ratio", "x", "xdot", "f_h", "f_h_true", "x_h", "wall_violation"]),
        bindings: vec![("scene", Binding::String(scene.to_string())), ("seed", Binding::Integer(seed)), ("sample_subject", Binding::Boolean(true))],
    }
}

/// The lab loop: "controller" (`controller_fmu`, the setpoint bounded by the lift's
/// walls) around "plant" (`plant_fmu`, the lift scene), both seeded with `seed`.
pub fn lab_loop(controller_fmu: &str, plant_fmu: &str, seed: u64) -> String {
    let scene = LabScene::lift();
    let seed = seed.min(i32::MAX as u64) as i64;
    let c = controller(controller_fmu, (scene.walls.lo, scene.walls.hi), seed);
    let p = plant::<LabPlantModel>(plant_fmu, &scene.name, seed);
    closed_loop::<LabPlantModel>("lab-loop", "Q-LMPVIC controller FMU closing the loop around the pHRC lab plant FMU (lift scene)", c, p)
}

/// The Panda lift loop: "controller" (`controller_fmu`, the setpoint bounded by the
/// scene's walls along its axis, `bounds`) around "plant" (`plant_fmu`, scene lift).
pub fn panda_lift_loop(controller_fmu: &str, plant_fmu: &str, seed: u64, bounds: (f64, f64)) -> String {
    let seed = seed.min(i32::MAX as u64) as i64;
    let c = controller(controller_fmu, bounds, seed);
    let p = plant::<PandaPlantModel>(plant_fmu, "lift", seed);
    closed_loop::<PandaPlantModel>("panda-lift-loop", "Q-LMPVIC controller FMU closing the loop around the Panda lift plant FMU (z axis)", c, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lab_loop_connects_outputs_to_inputs_of_the_same_type() {
        let s = lab_loop("qlmpvic.fmu", "qlmpvic_lab.fmu", 4);
        assert_eq!(s.matches("<ssd:Connection ").count(), 5);
        assert!(s.contains("source=\"resources/qlmpvic.fmu\"") && s.contains("source=\"resources/qlmpvic_lab.fmu\""));
        assert!(s.contains("<ssv:Parameter name=\"setpoint_min\"><ssv:Real value=\"0.3\"/>"));
        assert!(s.contains("<ssv:Parameter name=\"seed\"><ssv:Integer value=\"4\"/>"));
        for (from, to) in [("x", "x"), ("setpoint", "setpoint")] {
            assert!(s.contains(&format!("startConnector=\"{from}\" endElement=\"{}\" endConnector=\"{to}\"", if from == "x" { "controller" } else { "plant" })));
        }
        assert!(s.contains("<ssd:Connector name=\"x\" kind=\"output\"><ssc:Real/>"));
        assert!(s.contains("<ssd:Connector name=\"x\" kind=\"input\"><ssc:Real/>"));
    }
}
