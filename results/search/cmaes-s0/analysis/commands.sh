swarmjoco postevaluate results/search/cmaes-s0/run-00/champion.json --out results/search/cmaes-s0/analysis/postevaluation --label cmaes-s0 --seed 0 --quiet --workers 2 --repeats 100 --cycles 10000
swarmjoco postevaluate results/search/cmaes-s0/run-00/champion.json --out results/search/cmaes-s0/analysis/postevaluation-seed1 --label cmaes-s0 --seed 1 --quiet --workers 2 --repeats 100 --cycles 10000
swarmjoco analyze trajectory results/search/cmaes-s0/run-00/champion.json --env L --out results/search/cmaes-s0/analysis/trajectory --cycles 10000 --allow-failure
swarmjoco analyze trajectory results/search/cmaes-s0/run-00/champion.json --env R --out results/search/cmaes-s0/analysis/trajectory --cycles 10000 --attempts 2
swarmjoco render results/search/cmaes-s0/run-00/champion.json --env L --out results/search/cmaes-s0/analysis/video/trial_L.mp4 --mode postevaluation --cycles 10000 --seed 1891697486985583246 --start P1 --every 2 --fps 20
swarmjoco render results/search/cmaes-s0/run-00/champion.json --env R --out results/search/cmaes-s0/analysis/video/trial_R.mp4 --mode postevaluation --cycles 10000 --seed 105383413789113157 --start P2 --every 2 --fps 20
