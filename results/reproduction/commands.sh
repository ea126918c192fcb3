swarmjoco compare results/campaign/../search/mirror-ga-s0-cycles2000/run-00 results/campaign/mirror-ga-s1-cycles2000/run-00 --out results/reproduction/curves
swarmjoco postevaluate --combine results/reproduction/mirror-ga-s0-cycles2000/gen-00649/postevaluation results/reproduction/mirror-ga-s1-cycles2000/gen-00192/postevaluation --out results/reproduction/fig6
swarmjoco compare results/campaign/../search/mirror-ga-s0-cycles2000/run-00 results/campaign/mirror-ga-s1-cycles2000/run-00 --out results/reproduction/curves --force
swarmjoco postevaluate --combine results/reproduction/mirror-ga-s0-cycles2000/gen-00649/postevaluation results/reproduction/mirror-ga-s1-cycles2000/gen-00192/postevaluation --out results/reproduction/fig6
swarmjoco compare results/campaign/../search/mirror-ga-s0-cycles2000/run-00 results/campaign/mirror-ga-s1-cycles2000/run-00 --out results/reproduction/curves --force
swarmjoco compare results/campaign/../search/mirror-ga-s0-cycles2000/run-00 results/campaign/mirror-ga-s1-cycles2000/run-00 --out results/reproduction/curves --force
swarmjoco postevaluate --combine results/reproduction/mirror-ga-s0-cycles2000/gen-00649/postevaluation results/reproduction/mirror-ga-s1-cycles2000/gen-00343/postevaluation --out results/reproduction/fig6 --force
swarmjoco compare results/campaign/../search/mirror-ga-s0-cycles2000/run-00 results/campaign/mirror-ga-s1-cycles2000/run-00 --out results/reproduction/curves --force
swarmjoco postevaluate --combine results/reproduction/mirror-ga-s0-cycles2000/gen-00649/postevaluation results/reproduction/mirror-ga-s1-cycles2000/gen-00343/postevaluation --out results/reproduction/fig6 --force
swarmjoco compare results/campaign/mirror-ga-s0-cycles4000-from-gen649/run-00 results/campaign/../search/mirror-ga-s0-cycles2000/run-00 results/campaign/mirror-ga-s1-cycles2000/run-00 --out results/reproduction/curves --force
swarmjoco postevaluate --combine results/reproduction/mirror-ga-s0-cycles4000-from-gen649/gen-00044/postevaluation results/reproduction/mirror-ga-s0-cycles2000/gen-00649/postevaluation results/reproduction/mirror-ga-s1-cycles2000/gen-00504/postevaluation --out results/reproduction/fig6 --force
