model VehicleStartBaseline "Vehicle start, baseline"
  parameter Real engine_torque_par = 110.0 "$engine_torque";
  parameter Real engine_inertia = 0.25 "$engine_inertia";
  parameter Real engine_speed_initial = 200.0 "$engine_speed_initial";
  parameter Real clutch_torque = 150.0 "$clutch_torque";
  parameter Real vehicle_inertia = 1.0899810964083176 "$vehicle_inertia";
  Modelica.Mechanics.Rotational.Sources.ConstantTorque engine_torque(tau_constant = engine_torque_par) annotation(Placement(transformation(origin = {0.0, -40.0}, extent = {{-10.0, -10.0}, {10.0, 10.0}})));
  Modelica.Mechanics.Rotational.Components.Inertia engine(J = engine_inertia, phi(start = 0.0, fixed = true), w(start = engine_speed_initial, fixed = true)) annotation(Placement(transformation(origin = {60.0, -40.0}, extent = {{-10.0, -10.0}, {10.0, 10.0}})));
  Modelica.Mechanics.Rotational.Components.Clutch clutch(fn_max = clutch_torque, mu_pos = [0.0, 1.0], peak = 1.0, cgeo = 1.0) annotation(Placement(transformation(origin = {120.0, -40.0}, extent = {{-10.0, -10.0}, {10.0, 10.0}})));
  Modelica.Mechanics.Rotational.Components.Inertia vehicle(J = vehicle_inertia, phi(start = 0.0, fixed = true), w(start = 0.0, fixed = true)) annotation(Placement(transformation(origin = {180.0, -40.0}, extent = {{-10.0, -10.0}, {10.0, 10.0}})));
  Modelica.Blocks.Sources.Constant clutch_normal_force(k = 1.0);
equation
  connect(clutch_normal_force.y, clutch.f_normalized);
  connect(engine_torque.flange, engine.flange_a);
  connect(engine.flange_b, clutch.flange_a);
  connect(clutch.flange_b, vehicle.flange_a);
  annotation(experiment(StartTime = 0.0, StopTime = 3.0, Tolerance = 1e-05, Interval = 0.001), __vdlab(outputs = {"engine.w", "vehicle.w", "clutch.tau", "clutch.w_rel", "clutch.mode", "clutch.energy"}));
end VehicleStartBaseline;
