fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or("target/reproduce-try".into()));
    let t = std::time::Instant::now();
    let s = activetouch_experiments::reproduce(&out, quick).unwrap();
    eprintln!("{:?}", t.elapsed());
    for sec in s { for c in sec.claims { println!("{} | {} | {} | {} | {}", c.figure, c.claim, c.paper, c.ours, c.holds); } }
}
