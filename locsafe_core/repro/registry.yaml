# The project's own copy of the thesis figure/table registry: every figure and
# table of the thesis, with what the package's regenerated version must show
# and, for tables and plots with published values, the thesis's numbers.
# Loaded by locsafe_core.repro.registry; tests read this file, never ../shared. `kind`:
#   plot        data figure produced by running the package's code
#   trajectory  rollouts of trained/baseline agents drawn over the world map
#   diagram     schematic; regenerate it from the real objects (network modules,
#               env geometry, control loop) rather than drawing by hand
#   real-world  a photo or field test that no simulation can redo: produce the
#               named simulated analogue and say so in the caption
#   table       numbers; `thesis` holds the published values to compare against
# Captions in the book are to be written fresh, not copied from the thesis.

chapter3:   # chapters/ch3_prelims
  - {id: fig3.1, kind: diagram, shows: "agent-environment loop with replay buffer, drawn from the actual classes used"}
  - {id: ch3.tabular, kind: plot, shows: "not a thesis figure: MC vs Sarsa vs Q-learning learning curves on one small MDP, and REINFORCE vs actor-critic (with baseline) variance"}
  - {id: ch3.dqn, kind: plot, shows: "not a thesis figure: from-scratch DQN (Eq 3.24: replay + periodic target) learning curve beside stable-baselines3 DQN on the same task and seeds"}
  - {id: ch3.ppo, kind: plot, shows: "not a thesis figure: clipped surrogate g(eps,A) of Eq 3.28-3.29 plotted vs ratio; from-scratch PPO-clip beside stable-baselines3 PPO"}
  - {id: ch3.fastslam, kind: plot, shows: "not a thesis figure: FastSLAM 1.0 (Eq 3.30-3.33) particles, landmark ellipses, N_eff over time with resampling below N/2"}
  - {id: ch3.hector, kind: plot, shows: "not a thesis figure: Gauss-Newton scan matching (Eq 3.34-3.38) converging, and det of sigma^2 H^-1 (Eq 3.39) in a room vs a symmetric corridor vs open space"}

chapter4:   # chapters/ch4_ugv
  - {id: fig4.1, kind: diagram, shows: "yard between two buildings: straight path loses all landmarks, detour keeps them in range"}
  - {id: fig4.2, kind: plot, shows: "range-only position ambiguity: 1, 2, 3 landmarks -> ring, two points, one point"}
  - {id: fig4.3, kind: trajectory, shows: "indoor map with localisation-failure regions; a path into the symmetric corridor vs one that avoids it"}
  - {id: fig4.4, kind: trajectory, shows: "memoryless (MDP) agent oscillating A->B->A at a corridor entrance; LSTM agent escaping"}
  - {id: fig4.5, kind: diagram, shows: "system overview: sensors -> localisation -> relative goal -> agent -> velocity command"}
  - {id: fig4.6, kind: diagram, shows: "LSTM unrolled over time carrying hidden state into the Q head"}
  - {id: fig4.7, kind: plot, shows: "outdoor world: robot, goal, 5 m sensing circle, landmarks with 1 m collision radius, FastSLAM landmark estimates"}
  - {id: table4.1, kind: table, thesis: {learning_rate: 0.00025, discount: 0.99, epsilon_decay: 0.998, replay_buffer: 1000000, target_update: "every 10 episodes"}}
  - {id: fig4.8, kind: diagram, shows: "outdoor Q network: 74 inputs -> 512 -> 512 -> 5 linear"}
  - {id: fig4.9, kind: trajectory, shows: "agent trained and run with ground-truth pose cuts straight across open space"}
  - {id: fig4.10, kind: trajectory, shows: "same kind of agent run on FastSLAM estimates: (a) estimate diverges when no landmark is seen, (b) re-converges to a wrong pose; true vs estimated path"}
  - {id: fig4.11, kind: trajectory, shows: "agent trained with r_lost hugs landmarks; estimated path stays on the true path"}
  - {id: fig4.12, kind: plot, thesis: {success_rate_after_3000_episodes: 0.80, tests_per_evaluation: 100}, shows: "success rate vs training episode"}
  - {id: ch4.arrival_distance, kind: plot, shows: "not a thesis figure: for agents A, B and C, the distribution (CDF over all test tasks) of the true distance to the goal at a believed arrival, with d_gmin (the strict success rule) and the lenient 2 m radius marked"}
  - {id: ch4.stuck, kind: trajectory, shows: "not a thesis figure: agent C's time-outs on FastSLAM (thesis protocol), goal behind a wall first; the robot turning in place at the wall nearest the goal (the outdoor analogue of the Fig 4.4 local minimum)"}
  - {id: ch4.search_memory, kind: trajectory, shows: "not a thesis figure: agent C following its search memory's route on one test task at three moments; the memory's cell classes (known safe, blind, unknown, blocked), its mapped landmarks, its route and waypoint, the true and estimated paths"}
  - {id: ch4.extension, kind: table, shows: "not a thesis table: our search-memory extension (the search driver and agent C following its search memory with a steady bearing) beside the thesis's agent C and the map-knowing oracle, success rates under the strict and the lenient rule on the 300 further test tasks (the headline) and on the 100 test tasks, with the recorded rates of the two steps between C and the steady agent"}
  - {id: fig4.13, kind: diagram, shows: "indoor network: 72 beams + (d_g, beta) -> LSTM -> 3 dense -> 5 Q values"}
  - {id: fig4.14, kind: trajectory, shows: "robot driven from a feature-rich room into a long corridor"}
  - {id: fig4.15, kind: plot, shows: "det C jumps at corridor entry while pose error grows only slowly, along the fig4.14 run"}
  - {id: fig4.16, kind: plot, thesis: {success_rate: 0.85, episodes: 3300, localisation_failure_rate_start: 0.14, localisation_failure_rate_end: 0.06}, shows: "success rate and localisation-failure rate vs episode"}
  - {id: fig4.17, kind: trajectory, shows: "trained agent from random starts to random goals"}
  - {id: fig4.18, kind: trajectory, shows: "baseline without r_lost drives straight through corridors"}
  - {id: fig4.19, kind: trajectory, shows: "proposed agent pauses at a corridor entrance and takes the longer feature-rich route"}
  - {id: fig4.20, kind: trajectory, shows: "unseen layout 1 (includes a safe corridor-like passage the agent may avoid conservatively)"}
  - {id: fig4.21, kind: trajectory, shows: "unseen layout 2"}
  - {id: fig4.22, kind: trajectory, shows: "unseen layout 3"}

chapter5:   # chapters/ch5_drone
  - {id: fig5.1, kind: diagram, shows: "lake crossing: short path over water vs longer path over textured terrain"}
  - {id: fig5.2, kind: plot, shows: "(a) rendered terrain image (b) its semantic mask, same view"}
  - {id: ch5.vo_calibration, kind: plot, shows: "not a thesis figure: per terrain class, the distribution of visual odometry's RANSAC inliers per frame on scripted flights, the gap between the classes that must track and those that must fail, and the chosen failure threshold"}
  - {id: fig5.3, kind: diagram, shows: "hierarchical system: camera -> VO + segmentation -> PPO waypoint policy -> cascaded PID -> motors"}
  - {id: fig5.4, kind: diagram, shows: "high-level network: 3 conv + FC shared trunk, critic 2 FC, actor 3 FC, 8 actions"}
  - {id: fig5.5, kind: diagram, shows: "cascaded controller: position PID -> attitude -> body-rate -> mixer"}
  - {id: fig5.6, kind: plot, shows: "average training reward: VO-safe vs GT-state-based"}
  - {id: table5.1, kind: table, thesis: {vo_safe: {success: 0.78, rmse_m: [0.38, 0.31]}, gt_state_based: {success: 1.0, rmse_m: null}, vo_state_based: {success: 0.56, rmse_m: [1.10, 0.5]}}}
  - {id: fig5.7, kind: trajectory, shows: "VO-safe detours around trees/water and arrives; VO-state-based loses VO over trees"}
  - {id: fig5.8, kind: trajectory, shows: "an unseen terrain layout: VO-state-based fails over water, VO-safe succeeds without retraining"}
  - {id: fig5.9, kind: plot, shows: "VO estimate vs ground truth for gentle vs violent motion"}
  - {id: fig5.10, kind: trajectory, shows: "four-corner square task: 1 m hierarchical legs vs 5 m direct legs; VO error along path, VO lost on last leg of the direct one"}
  - {id: fig5.11, kind: plot, shows: "roll/pitch responses of the cascaded controller to 1 m vs longer waypoint steps"}
  - {id: fig5.12, kind: real-world, analogue: "drone model parameters and camera intrinsics used in simulation, as a table"}
  - {id: fig5.13, kind: real-world, analogue: "simulated view of tree canopy texture"}
  - {id: fig5.14, kind: real-world, analogue: "ORB features detected on the simulated canopy"}
  - {id: fig5.15, kind: real-world, analogue: "static camera over wind-moved canopy: VO drift vs ground truth"}
  - {id: fig5.16, kind: real-world, analogue: "textured floor with a featureless white patch between start and goal"}
  - {id: fig5.17, kind: real-world, analogue: "features detected on floor vs patch"}
  - {id: fig5.18, kind: real-world, analogue: "VO-safe policy skirts the patch; VO-estimated path continuous"}
  - {id: fig5.19, kind: real-world, analogue: "hovering entirely over the patch: VO lost, estimate drifts"}

chapter6:   # chapters/ch6_tracking
  - {id: fig6.1, kind: trajectory, shows: "tracker follows target through spheres, target kept in view"}
  - {id: fig6.2, kind: diagram, shows: "planner pipeline (sensing, mapping, planning, optimisation) vs one network"}
  - {id: fig6.3, kind: diagram, shows: "task geometry: camera frame, target, obstacles, distance band"}
  - {id: fig6.4, kind: diagram, shows: "teacher-student loop: selector takes teacher action with probability epsilon"}
  - {id: fig6.5, kind: diagram, shows: "horizontal angle gamma and vertical angle psi to target vs FOV alpha, beta"}
  - {id: fig6.6, kind: diagram, shows: "occlusion test: line of sight vs inflated sphere, behind-camera case"}
  - {id: fig6.7, kind: plot, shows: "(a) rendered colour view (b) depth image of the same scene"}
  - {id: fig6.8, kind: diagram, shows: "vision networks: 3 conv + FC extractor shared by actor and critic, concatenated with state"}
  - {id: table6.1, kind: table, thesis: {steps: [750000.0, 2250000.0, 50000000.0], mean_episode_length: [41.34, 306.90, 473.80], mean_reward: [-11.47, -14.89, -1.27]}}
  - {id: fig6.9, kind: plot, shows: "top view of an episode layout: spheres, target goal, start points"}
  - {id: fig6.10, kind: plot, shows: "teacher average training reward, dip then rise to about -1.5"}
  - {id: fig6.11, kind: trajectory, shows: "trained teacher tracking"}
  - {id: fig6.12, kind: plot, shows: "teacher: gamma and psi near zero over the episode"}
  - {id: table6.2, kind: table, thesis: {steps: [425000.0, 700000.0, 2000000.0], mean_episode_length: [37.5, 128.04, 16.84], mean_reward: [-12.25, -18.53, -10.05]}}
  - {id: fig6.13, kind: plot, shows: "vision-standard (two visibility weights, w=1 and w=0.1) stuck near -10; vision-student rising to about -1.5"}
  - {id: fig6.14, kind: trajectory, shows: "vision-standard stage 1: short episode, target escapes"}
  - {id: fig6.15, kind: plot, shows: "stage 1 speed: tracker slower than target"}
  - {id: fig6.16, kind: trajectory, shows: "vision-standard stage 2: erratic following"}
  - {id: fig6.17, kind: plot, shows: "stage 2 speed oscillating around target speed"}
  - {id: fig6.18, kind: plot, shows: "stage 2 roll/pitch swinging violently"}
  - {id: fig6.19, kind: plot, shows: "stage 2 gamma/psi leaving the FOV"}
  - {id: fig6.20, kind: trajectory, shows: "vision-standard stage 3: flies away fast (the -10 local minimum)"}
  - {id: fig6.21, kind: plot, shows: "stage 3 speed far above target speed"}
  - {id: fig6.22, kind: trajectory, shows: "vision-student follows and avoids spheres"}
  - {id: fig6.23, kind: plot, shows: "student speed matches target"}
  - {id: fig6.24, kind: plot, shows: "student attitude smooth"}
  - {id: fig6.25, kind: plot, shows: "student gamma/psi small, inside FOV"}
  - {id: table6.3, kind: table, thesis: {planner_ms_cited: {"[217]": 15.56, "[169]": 12.67, "[170]": 5.2}, vision_student_ms: {cpu_i7_6700: 7.4, gpu: 4.5}}, shows: "measure the student network forward on this machine (and GPU when one is available); cited planner numbers marked as cited"}
