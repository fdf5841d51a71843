//! The Panda lift plant FMU's binary: the FMI 2.0 and 3.0 C APIs of
//! [`qlmpvic_fmi::panda::PandaPlantModel`]. Nothing else links these symbols.

qlmpvic_fmi::export_fmi2!(qlmpvic_fmi::panda::PandaPlantModel);
qlmpvic_fmi::export_fmi3!(qlmpvic_fmi::panda::PandaPlantModel);
