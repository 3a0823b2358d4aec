//! A run folder read back: report.json, run.mcap, trace.csv and scenario.toml.
//!
//! `supervisor soak` checks every run's folder with these readers, and the end-to-end tests read
//! the same files with them, so both agree on what a file says. Every error names the file.

use super::{MCAP_FILE, REPORT_FILE, SCENARIO_FILE, TRACE_FILE};
use contract::config::ConfigError;
use contract::{Report, Scenario, TRACE_HEADER};
use serde_json::Value;
use std::collections::BTreeMap;
use std::ops::Index;
use std::path::{Path, PathBuf};

/// A run-folder file that cannot be read, or does not say what it should.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not JSON", path.display())]
    NotJson {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{} is not a report.json", path.display())]
    NotReport {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{} is not an MCAP file", path.display())]
    NotMcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    /// Reading stops here: a killed writer leaves an unfinished chunk at the end. This and the
    /// next carry their cause in the message, as the soak reports them, one line each.
    #[error("{}: unreadable message: {error}", path.display())]
    UnreadableMessage {
        path: PathBuf,
        error: mcap::McapError,
    },
    #[error("{}: a {topic} message is not JSON: {error}", path.display())]
    MessageNotJson {
        path: PathBuf,
        topic: String,
        error: serde_json::Error,
    },
    #[error("{}: {reason}", path.display())]
    Trace { path: PathBuf, reason: String },
    #[error(transparent)]
    Scenario(#[from] ConfigError),
}

fn read_text(path: &Path) -> Result<String, RunFolderError> {
    std::fs::read_to_string(path).map_err(|source| RunFolderError::Read {
        path: path.to_owned(),
        source,
    })
}

/// report.json as JSON, whatever its fields.
pub fn report_json(dir: &Path) -> Result<Value, RunFolderError> {
    let path = dir.join(REPORT_FILE);
    serde_json::from_str(&read_text(&path)?)
        .map_err(|source| RunFolderError::NotJson { path, source })
}

/// report.json, typed.
pub fn report(dir: &Path) -> Result<Report, RunFolderError> {
    report_from_json(dir, report_json(dir)?)
}

/// The typed report of `json`, as read by [`report_json`] from `dir`'s report.json.
pub fn report_from_json(dir: &Path, json: Value) -> Result<Report, RunFolderError> {
    serde_json::from_value(json).map_err(|source| RunFolderError::NotReport {
        path: dir.join(REPORT_FILE),
        source,
    })
}

/// report.json fields that may be null without being a non-finite number.
pub const OPTIONAL_REPORT_FIELDS: &[&str] = &[
    "rise_time_s",
    "settling_time_s",
    "detected_after_ms",
    "recovered_after_ms",
    // timing.loop_allocations (plant and controller: timing.loop_page_faults too)
    "plant",
    "plant_pool_hits",
    "plant_samples_sent",
    "controller",
    "controller_pool_hits",
    "controller_samples_sent",
];

/// Non-finite numbers in a report: JSON has no NaN, so serde_json writes one as null; a null
/// where no optional field ([`OPTIONAL_REPORT_FIELDS`]) is, or a "NaN"/"inf" string, counts.
pub fn non_finite_in_report(report: &Value) -> u64 {
    fn walk(key: Option<&str>, v: &Value) -> u64 {
        match v {
            Value::Null => u64::from(!key.is_some_and(|k| OPTIONAL_REPORT_FIELDS.contains(&k))),
            Value::String(s) => {
                let s = s.to_ascii_lowercase();
                u64::from(matches!(
                    s.as_str(),
                    "nan" | "inf" | "-inf" | "infinity" | "-infinity"
                ))
            }
            Value::Array(a) => a.iter().map(|v| walk(key, v)).sum(),
            Value::Object(o) => o.iter().map(|(k, v)| walk(Some(k), v)).sum(),
            _ => 0,
        }
    }
    walk(None, report)
}

/// Every null in `v`: the recorder writes a non-finite number as null, and has no other nulls.
pub fn count_nulls(v: &Value) -> u64 {
    match v {
        Value::Null => 1,
        Value::Array(a) => a.iter().map(count_nulls).sum(),
        Value::Object(o) => o.values().map(count_nulls).sum(),
        _ => 0,
    }
}

/// run.mcap, read into memory.
pub struct Mcap {
    path: PathBuf,
    bytes: Vec<u8>,
}

/// One recorded message: its channel's topic and its JSON payload.
#[derive(Debug, Clone, PartialEq)]
pub struct JsonMessage {
    pub topic: String,
    pub value: Value,
}

/// JSON messages by topic, in file order.
pub type Topics = BTreeMap<String, Vec<Value>>;

impl Mcap {
    /// `dir`'s run.mcap.
    pub fn read(dir: &Path) -> Result<Self, RunFolderError> {
        Self::open(&dir.join(MCAP_FILE))
    }

    /// An MCAP file by its path.
    pub fn open(path: &Path) -> Result<Self, RunFolderError> {
        let bytes = std::fs::read(path).map_err(|source| RunFolderError::Read {
            path: path.to_owned(),
            source,
        })?;
        // The readers stop quietly at the first unreadable record, as they must for a file cut
        // short; a file that does not even start as an MCAP is not one.
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RunFolderError::NotMcap {
                path: path.to_owned(),
                source: mcap::McapError::BadMagic,
            });
        }
        Ok(Self {
            path: path.to_owned(),
            bytes,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The metadata record `name` (the supervisor writes `config`: what ran), read from the
    /// start of the file, so a file whose writer was killed still has it. `None` if absent.
    pub fn metadata(&self, name: &str) -> Result<Option<BTreeMap<String, String>>, RunFolderError> {
        Ok(self.records()?.find_map(|record| match record {
            mcap::records::Record::Metadata(m) if m.name == name => Some(m.metadata),
            _ => None,
        }))
    }

    /// The file's records up to the first unreadable one: what follows it cannot be trusted,
    /// and what the supervisor writes first (channels, metadata) comes before any cut.
    fn records(&self) -> Result<impl Iterator<Item = mcap::records::Record<'_>>, RunFolderError> {
        let options = mcap::read::Options::IgnoreEndMagic.into();
        let reader =
            mcap::read::LinearReader::new_with_options(&self.bytes, options).map_err(|source| {
                RunFolderError::NotMcap {
                    path: self.path.clone(),
                    source,
                }
            })?;
        Ok(reader.map_while(Result::ok))
    }

    /// True when the file ends with a summary section: the writer finished it.
    pub fn has_summary(&self) -> bool {
        matches!(mcap::Summary::read(&self.bytes), Ok(Some(_)))
    }

    /// The messages in file order, each parsed as JSON. A message that is not JSON is an
    /// error and the next one follows; an unreadable one is an error and the last item.
    pub fn messages(&self) -> Result<Messages<'_>, RunFolderError> {
        Ok(Messages {
            raw: self.raw_messages()?,
        })
    }

    /// The messages in file order as the MCAP reader gives them (topic in `channel`, payload
    /// in `data`), for readers that parse straight into their own types. An unreadable one is
    /// an error and the last item.
    pub fn raw_messages(&self) -> Result<RawMessages<'_>, RunFolderError> {
        let stream =
            mcap::MessageStream::new(&self.bytes).map_err(|source| RunFolderError::NotMcap {
                path: self.path.clone(),
                source,
            })?;
        Ok(RawMessages {
            path: &self.path,
            stream: Some(stream),
        })
    }

    /// Every message by topic; any message that cannot be read is an error.
    pub fn by_topic(&self) -> Result<Topics, RunFolderError> {
        let mut topics = Topics::new();
        for message in self.messages()? {
            let JsonMessage { topic, value } = message?;
            topics.entry(topic).or_default().push(value);
        }
        Ok(topics)
    }

    /// The messages by topic up to the first that cannot be read, and what stopped the reading
    /// (`None`: the whole file was read), for a file whose writer may have been killed.
    pub fn readable_by_topic(&self) -> Result<(Topics, Option<RunFolderError>), RunFolderError> {
        let mut topics = Topics::new();
        for message in self.messages()? {
            match message {
                Ok(JsonMessage { topic, value }) => topics.entry(topic).or_default().push(value),
                Err(e) => return Ok((topics, Some(e))),
            }
        }
        Ok((topics, None))
    }
}

/// The messages of a [`Mcap`], unparsed: see [`Mcap::raw_messages`].
pub struct RawMessages<'a> {
    path: &'a Path,
    /// `None` after an unreadable message: what follows it cannot be trusted.
    stream: Option<mcap::MessageStream<'a>>,
}

impl<'a> Iterator for RawMessages<'a> {
    type Item = Result<mcap::Message<'a>, RunFolderError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.stream.as_mut()?.next()? {
            Ok(m) => Some(Ok(m)),
            Err(error) => {
                self.stream = None;
                Some(Err(RunFolderError::UnreadableMessage {
                    path: self.path.to_owned(),
                    error,
                }))
            }
        }
    }
}

/// The messages of a [`Mcap`], see [`Mcap::messages`].
pub struct Messages<'a> {
    raw: RawMessages<'a>,
}

impl Iterator for Messages<'_> {
    type Item = Result<JsonMessage, RunFolderError>;

    fn next(&mut self) -> Option<Self::Item> {
        let message = match self.raw.next()? {
            Ok(m) => m,
            Err(e) => return Some(Err(e)),
        };
        let topic = message.channel.topic.clone();
        Some(match serde_json::from_slice(&message.data) {
            Ok(value) => Ok(JsonMessage { topic, value }),
            Err(error) => Err(RunFolderError::MessageNotJson {
                path: self.raw.path.to_owned(),
                topic,
                error,
            }),
        })
    }
}

/// What run.mcap shows, read message by message without keeping them (long runs cost no
/// memory): the `seq` stream of one topic and the nulls of all.
#[derive(Debug)]
pub struct McapCheck {
    /// The `seq` numbers of the topic asked for.
    pub seq: SeqStream,
    /// Nulls in every message: the recorder writes non-finite numbers as null.
    pub nulls: u64,
    /// The last message that could not be read: one that is not JSON is skipped, reading stops
    /// at an unreadable one.
    pub problem: Option<RunFolderError>,
}

impl McapCheck {
    /// Checks `dir`'s run.mcap, following the `seq` of `topic`'s messages.
    pub fn read(dir: &Path, topic: &str) -> Result<Self, RunFolderError> {
        let mcap = Mcap::read(dir)?;
        let mut check = Self {
            seq: SeqStream::default(),
            nulls: 0,
            problem: None,
        };
        for message in mcap.messages()? {
            match message {
                Ok(m) => {
                    check.nulls += count_nulls(&m.value);
                    if m.topic == topic {
                        check.seq.push(m.value["seq"].as_u64());
                    }
                }
                Err(e) => check.problem = Some(e),
            }
        }
        Ok(check)
    }
}

/// A stream of `seq` numbers (+1 per message from one publisher), checked for gaps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqStream {
    /// Messages seen.
    pub count: u64,
    /// Seq numbers missing between consecutive messages, plus one for each message that repeats
    /// or goes back, or has no `seq`.
    pub gaps: u64,
    /// The first and the last `seq` seen.
    pub first: Option<u64>,
    pub last: Option<u64>,
}

impl SeqStream {
    /// The `seq` fields of `messages`, in order.
    pub fn of(messages: &[Value]) -> Self {
        let mut stream = Self::default();
        for m in messages {
            stream.push(m["seq"].as_u64());
        }
        stream
    }

    /// Takes the next message's `seq` (`None`: it has none).
    pub fn push(&mut self, seq: Option<u64>) {
        self.count += 1;
        let Some(seq) = seq else {
            self.gaps += 1;
            return;
        };
        if let Some(last) = self.last {
            self.gaps += if seq > last { seq - last - 1 } else { 1 };
        }
        self.first.get_or_insert(seq);
        self.last = Some(seq);
    }
}

/// trace.csv, its columns named by its header ([`TRACE_HEADER`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    columns: Vec<String>,
    rows: Vec<[f64; 21]>,
}

/// One row of a [`Trace`]: `row["k1"]` is its k1.
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    columns: &'a [String],
    values: &'a [f64; 21],
}

/// trace.csv as text: two runs compare equal as text exactly when they are equal as numbers.
pub fn trace_text(dir: &Path) -> Result<String, RunFolderError> {
    read_text(&dir.join(TRACE_FILE))
}

impl Trace {
    /// `dir`'s trace.csv.
    pub fn read(dir: &Path) -> Result<Self, RunFolderError> {
        let path = dir.join(TRACE_FILE);
        Self::parse(&read_text(&path)?).map_err(|reason| RunFolderError::Trace { path, reason })
    }

    /// A trace from its text: the header must be [`TRACE_HEADER`], every field a number.
    pub fn parse(text: &str) -> Result<Self, String> {
        let rows = contract::trace::read_trace(text)?;
        let header = text.lines().next().unwrap_or_default();
        Ok(Self {
            columns: header.split(',').map(str::to_owned).collect(),
            rows,
        })
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The column names, in file order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// The values of column `name`, one per row.
    ///
    /// # Panics
    /// If the header has no column `name`.
    pub fn column(&self, name: &str) -> Vec<f64> {
        let i = column_index(&self.columns, name);
        self.rows.iter().map(|r| r[i]).collect()
    }

    /// The rows, in time order.
    pub fn rows(&self) -> impl DoubleEndedIterator<Item = Row<'_>> + ExactSizeIterator {
        self.rows.iter().map(|values| Row {
            columns: &self.columns,
            values,
        })
    }

    /// Values that are NaN or infinite (the writer refuses them, so any is a bug).
    pub fn non_finite(&self) -> u64 {
        self.rows
            .iter()
            .flatten()
            .filter(|v| !v.is_finite())
            .count() as u64
    }
}

impl Row<'_> {
    /// Column `name`, if the header has it.
    pub fn get(&self, name: &str) -> Option<f64> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.values[i])
    }
}

impl Index<&str> for Row<'_> {
    type Output = f64;

    /// # Panics
    /// If the header has no column `name`.
    fn index(&self, name: &str) -> &f64 {
        &self.values[column_index(self.columns, name)]
    }
}

fn column_index(columns: &[String], name: &str) -> usize {
    columns
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("trace.csv has no column `{name}` (it has {TRACE_HEADER})"))
}

/// scenario.toml: the scenario the run's processes were given, plant parameters and all.
pub fn scenario(dir: &Path) -> Result<Scenario, RunFolderError> {
    let path = dir.join(SCENARIO_FILE);
    Ok(Scenario::parse(
        &path.display().to_string(),
        &read_text(&path)?,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// A fresh folder under the system's temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            let dir = std::env::temp_dir().join(format!(
                "run-folder-{name}-{}-{:?}",
                std::process::id(),
                std::thread::current().id()
            ));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            Self(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// The error and its sources, as anyhow's `{:#}` prints them.
    fn chain(e: &RunFolderError) -> String {
        let mut text = e.to_string();
        let mut source = std::error::Error::source(e);
        while let Some(s) = source {
            text += &format!(": {s}");
            source = s.source();
        }
        text
    }

    #[test]
    fn seq_streams_count_messages_and_gaps() {
        let stream = |seqs: &[Option<u64>]| {
            let mut s = SeqStream::default();
            seqs.iter().for_each(|&q| s.push(q));
            s
        };
        assert_eq!(stream(&[]), SeqStream::default());
        let ok = stream(&[Some(3), Some(4), Some(5)]);
        assert_eq!(
            (ok.count, ok.gaps, ok.first, ok.last),
            (3, 0, Some(3), Some(5))
        );
        assert_eq!(stream(&[Some(0), Some(3)]).gaps, 2, "two missing");
        assert_eq!(stream(&[Some(0), Some(1), Some(1)]).gaps, 1, "a repeat");
        assert_eq!(
            stream(&[Some(0), Some(5), Some(2)]).gaps,
            5,
            "4 missing, 1 back"
        );
        let none = stream(&[Some(0), None, Some(1)]);
        assert_eq!((none.count, none.gaps), (3, 1), "no seq counts");
        let messages = [json!({"seq": 7}), json!({"seq": 8}), json!({"t": 1})];
        let of = SeqStream::of(&messages);
        assert_eq!(
            (of.count, of.gaps, of.first, of.last),
            (3, 1, Some(7), Some(8))
        );
    }

    #[test]
    fn nulls_count_everywhere_in_messages_but_only_outside_optional_fields_in_reports() {
        let v = json!({"a": null, "b": [1.0, null, {"c": null}], "rise_time_s": null});
        assert_eq!(count_nulls(&v), 4);
        assert_eq!(non_finite_in_report(&v), 3);
        let strings = json!({"x": "NaN", "y": ["-inf", "Infinity", "ok"], "z": 1.5});
        assert_eq!(non_finite_in_report(&strings), 3);
        assert_eq!(count_nulls(&strings), 0);
    }

    #[test]
    fn reports_read_typed_and_raw_and_errors_name_the_file() {
        let tmp = TempDir::new("report");
        let err = report_json(&tmp.0).unwrap_err();
        assert!(matches!(err, RunFolderError::Read { .. }), "{err:?}");
        assert!(chain(&err).contains("report.json"), "{}", chain(&err));

        std::fs::write(tmp.0.join(REPORT_FILE), "{ not json").unwrap();
        let err = report_json(&tmp.0).unwrap_err();
        assert!(
            err.to_string().ends_with("report.json is not JSON"),
            "{err}"
        );

        std::fs::write(tmp.0.join(REPORT_FILE), r#"{"scenario": "slalom"}"#).unwrap();
        assert_eq!(report_json(&tmp.0).unwrap()["scenario"], "slalom");
        let err = report(&tmp.0).unwrap_err();
        assert!(matches!(err, RunFolderError::NotReport { .. }), "{err:?}");
        assert!(
            chain(&err).contains("is not a report.json: missing field"),
            "{}",
            chain(&err)
        );
    }

    #[test]
    fn a_written_report_reads_back_typed_and_finite() {
        let tmp = TempDir::new("typed");
        let scenario = Scenario::resolve("slalom").unwrap();
        let mut metrics = contract::MetricsAccumulator::for_scenario(&scenario);
        for k in 0..3 {
            let t = k as f64 * scenario.dt_s;
            metrics.record(t, [0.1, -0.1], [0.9, 1.1], [1.0, 0.5], 0.01);
        }
        let written = Report {
            scenario: scenario.name.clone(),
            law: "sc".into(),
            scheduler: "fixed".into(),
            mode: "offline".into(),
            dt_s: scenario.dt_s,
            duration_s: scenario.duration_s,
            cycles: 3,
            initial_gains: contract::GainSet::PAPER_DEFAULT,
            outcome: contract::Outcome {
                status: contract::Status::Completed,
                message: "completed 3 periods".into(),
                t_s: 0.003,
            },
            metrics: metrics.finish(),
            timing: None,
            samples: None,
            live: None,
            rejected: None,
            faults: Vec::new(),
            gain_sets: Vec::new(),
        };
        written.write(&tmp.0.join(REPORT_FILE)).unwrap();
        assert_eq!(report(&tmp.0).unwrap(), written);
        assert_eq!(non_finite_in_report(&report_json(&tmp.0).unwrap()), 0);
    }

    fn write_mcap(path: &Path, messages: &[(&str, Value)], finish: bool) {
        let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .create(file)
            .unwrap();
        let mut channels = BTreeMap::new();
        for (i, (topic, value)) in messages.iter().enumerate() {
            let channel = *channels.entry(*topic).or_insert_with(|| {
                writer
                    .add_channel(0, topic, "json", &BTreeMap::new())
                    .unwrap()
            });
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            writer
                .write_to_known_channel(&header, value.to_string().as_bytes())
                .unwrap();
        }
        if finish {
            writer.finish().unwrap();
        } else {
            writer.flush().unwrap();
            std::mem::forget(writer);
        }
    }

    #[test]
    fn mcap_messages_read_by_topic_with_the_summary_seen() {
        let tmp = TempDir::new("mcap");
        let messages = [
            ("/state", json!({"seq": 0, "v": [1.0, null]})),
            ("/torque", json!({"seq": 0})),
            ("/state", json!({"seq": 1})),
        ];
        write_mcap(&tmp.0.join(MCAP_FILE), &messages, true);
        let mcap = Mcap::read(&tmp.0).unwrap();
        assert!(mcap.has_summary());
        let topics = mcap.by_topic().unwrap();
        assert_eq!(
            topics["/state"],
            [messages[0].1.clone(), messages[2].1.clone()]
        );
        assert_eq!(topics["/torque"].len(), 1);
        let nulls: u64 = topics.values().flatten().map(count_nulls).sum();
        assert_eq!(nulls, 1);
        let (readable, stopped) = mcap.readable_by_topic().unwrap();
        assert_eq!((readable, stopped.is_none()), (topics, true));
        let check = McapCheck::read(&tmp.0, "/state").unwrap();
        assert_eq!((check.seq.count, check.seq.gaps, check.nulls), (2, 0, 1));
        assert!(check.problem.is_none());
    }

    #[test]
    fn an_unfinished_mcap_has_no_summary_and_reads_up_to_its_end() {
        let tmp = TempDir::new("unfinished");
        let path = tmp.0.join(MCAP_FILE);
        let messages: Vec<_> = (0..50).map(|i| ("/state", json!({"seq": i}))).collect();
        write_mcap(&path, &messages, true);
        // A killed writer: the file ends in the middle of a record.
        let bytes = std::fs::read(&path).unwrap();
        let cut = bytes.len() / 2;
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let mcap = Mcap::read(&tmp.0).unwrap();
        assert!(!mcap.has_summary());
        assert!(mcap.by_topic().is_err());
        let (topics, stopped) = mcap.readable_by_topic().unwrap();
        let err = stopped.expect("reading stopped at the cut");
        assert!(
            matches!(err, RunFolderError::UnreadableMessage { .. }),
            "{err:?}"
        );
        assert!(
            err.to_string().contains("run.mcap: unreadable message"),
            "{err}"
        );
        let states = SeqStream::of(&topics["/state"]);
        assert!(states.count > 0 && states.count < 50, "{states:?}");
        assert_eq!((states.gaps, states.first), (0, Some(0)));
        let check = McapCheck::read(&tmp.0, "/state").unwrap();
        assert_eq!(check.seq, states);
        assert!(matches!(
            check.problem,
            Some(RunFolderError::UnreadableMessage { .. })
        ));
        // After an unreadable message the iterator ends.
        let items: Vec<_> = mcap.messages().unwrap().collect();
        assert!(items.last().unwrap().is_err());
        assert_eq!(items.iter().filter(|m| m.is_err()).count(), 1);
    }

    #[test]
    fn a_message_that_is_not_json_is_an_error_naming_its_topic_and_reading_goes_on() {
        let tmp = TempDir::new("notjson");
        let path = tmp.0.join(MCAP_FILE);
        {
            let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
            let mut writer = mcap::Writer::new(file).unwrap();
            let channel = writer
                .add_channel(0, "/events", "json", &BTreeMap::new())
                .unwrap();
            for (i, data) in [&b"{oops"[..], &b"{\"seq\": 1}"[..]].iter().enumerate() {
                let header = mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i as u32,
                    log_time: 0,
                    publish_time: 0,
                };
                writer.write_to_known_channel(&header, data).unwrap();
            }
            writer.finish().unwrap();
        }
        let mcap = Mcap::read(&tmp.0).unwrap();
        let items: Vec<_> = mcap.messages().unwrap().collect();
        assert_eq!(items.len(), 2);
        let err = items[0].as_ref().unwrap_err();
        assert!(
            err.to_string().contains("a /events message is not JSON"),
            "{err}"
        );
        assert_eq!(items[1].as_ref().unwrap().value["seq"], 1);
        assert!(mcap.by_topic().is_err());

        // A file that does not start as an MCAP is refused when opened, not read as one cut
        // short before its first message.
        std::fs::write(&path, b"not an mcap file").unwrap();
        let err = Mcap::read(&tmp.0).err().expect("not an MCAP");
        assert!(
            err.to_string().contains("run.mcap is not an MCAP file"),
            "{err}"
        );
    }

    #[test]
    fn trace_columns_are_read_by_name_from_the_header() {
        let tmp = TempDir::new("trace");
        let row = |t: f64| {
            (0..21)
                .map(|i| if i == 0 { t } else { t * 100.0 + i as f64 })
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let text = format!("{TRACE_HEADER}\n{}\n{}\n", row(0.0), row(0.001));
        std::fs::write(tmp.0.join(TRACE_FILE), &text).unwrap();
        let trace = Trace::read(&tmp.0).unwrap();
        assert_eq!(trace_text(&tmp.0).unwrap(), text);
        assert_eq!(trace.len(), 2);
        assert_eq!(trace.columns().len(), 21);
        assert_eq!(trace.column("t"), [0.0, 0.001]);
        assert_eq!(trace.column("k1"), [15.0, 15.1]);
        assert_eq!(trace.column("d2"), [20.0, 20.1]);
        let last = trace.rows().last().unwrap();
        assert_eq!((last["e_v"], last["sigma2"]), (9.1, 14.1));
        assert_eq!(last.get("psi"), Some(4.1));
        assert_eq!(last.get("nope"), None);
        assert_eq!(trace.non_finite(), 0);

        // NaN and inf parse as numbers, so a trace that has them is read and they are counted.
        let bad = format!("{TRACE_HEADER}\n{}\n", row(0.0).replacen(",1,", ",NaN,", 1));
        let bad = bad.replacen(",2,", ",inf,", 1);
        assert_eq!(Trace::parse(&bad).unwrap().non_finite(), 2);
    }

    #[test]
    #[should_panic(expected = "trace.csv has no column `kappa`")]
    fn an_unknown_trace_column_is_a_panic_naming_it() {
        let trace = Trace::parse(&format!("{TRACE_HEADER}\n")).unwrap();
        trace.column("kappa");
    }

    #[test]
    fn trace_errors_name_the_file_and_the_line() {
        let tmp = TempDir::new("badtrace");
        std::fs::write(tmp.0.join(TRACE_FILE), "t,x\n0,1\n").unwrap();
        let err = Trace::read(&tmp.0).unwrap_err();
        assert!(
            err.to_string().contains("trace.csv: unexpected header"),
            "{err}"
        );
        std::fs::write(tmp.0.join(TRACE_FILE), format!("{TRACE_HEADER}\n0,1\n")).unwrap();
        let err = Trace::read(&tmp.0).unwrap_err();
        assert!(err.to_string().contains("trace.csv: line 2"), "{err}");
    }

    #[test]
    fn the_scenario_reads_back_with_its_plant() {
        let tmp = TempDir::new("scenario");
        let slalom = Scenario::resolve("slalom").unwrap();
        std::fs::write(tmp.0.join(SCENARIO_FILE), toml::to_string(&slalom).unwrap()).unwrap();
        assert_eq!(scenario(&tmp.0).unwrap(), slalom);
        std::fs::write(tmp.0.join(SCENARIO_FILE), "duration_s = \"long\"").unwrap();
        let err = scenario(&tmp.0).unwrap_err();
        assert!(err.to_string().contains("scenario.toml"), "{err}");
    }
}
