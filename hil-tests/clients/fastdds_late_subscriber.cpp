// A plain eProsima Fast DDS subscriber (the DDS under ROS 2's default rmw, rmw_fastrtps), as a
// late-joining ROS 2 node limited to loopback the way ROS_LOCALHOST_ONLY=1 limits it: the
// builtin transports off and one UDPv4 transport whitelisted to 127.0.0.1 (rmw_fastrtps_shared_cpp
// `participant.cpp`). It reads one sample of each topic named on the command line with the QoS a
// latched ROS 2 topic has (reliable, transient local, keep last 1), and prints each as a line
// `<topic> <hex of the serialized payload, encapsulation header included>`, for the caller to
// decode with the message's IDL. It exits 1 naming the topics that sent nothing in time.
//
//   fastdds_late_subscriber DOMAIN TIMEOUT_S TOPIC=TYPE [TOPIC=TYPE ...]
//
// Built against Debian's libfastrtps-dev (Fast DDS 2.9) by `.ci/run`.

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

using namespace eprosima::fastdds::dds;
using eprosima::fastdds::rtps::UDPv4TransportDescriptor;
using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;

namespace {

// A sample as the bytes on the wire.
struct RawSample {
    std::vector<unsigned char> bytes;
};

// A type known by name only: the payload is kept as it came.
class RawType : public TopicDataType {
public:
    explicit RawType(const std::string& name) {
        setName(name.c_str());
        m_typeSize = 1 << 16;
        m_isGetKeyDefined = false;
        auto_fill_type_object(false);
        auto_fill_type_information(false);
    }

    bool serialize(void* data, SerializedPayload_t* payload) override {
        auto* s = static_cast<RawSample*>(data);
        if (s->bytes.size() > payload->max_size) {
            return false;
        }
        std::memcpy(payload->data, s->bytes.data(), s->bytes.size());
        payload->length = static_cast<uint32_t>(s->bytes.size());
        return true;
    }

    bool deserialize(SerializedPayload_t* payload, void* data) override {
        auto* s = static_cast<RawSample*>(data);
        s->bytes.assign(payload->data, payload->data + payload->length);
        return true;
    }

    std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
        return [data]() { return static_cast<uint32_t>(static_cast<RawSample*>(data)->bytes.size()); };
    }

    void* createData() override { return new RawSample(); }

    void deleteData(void* data) override { delete static_cast<RawSample*>(data); }

    bool getKey(void*, InstanceHandle_t*, bool) override { return false; }
};

std::string hex(const std::vector<unsigned char>& bytes) {
    static const char digits[] = "0123456789abcdef";
    std::string out;
    out.reserve(bytes.size() * 2);
    for (unsigned char b : bytes) {
        out.push_back(digits[b >> 4]);
        out.push_back(digits[b & 15]);
    }
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: %s DOMAIN TIMEOUT_S TOPIC=TYPE [TOPIC=TYPE ...]\n", argv[0]);
        return 2;
    }
    const int domain = std::atoi(argv[1]);
    const double timeout_s = std::atof(argv[2]);

    DomainParticipantQos pqos = PARTICIPANT_QOS_DEFAULT;
    pqos.name("fastdds_late_subscriber");
    auto udp = std::make_shared<UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.emplace_back("127.0.0.1");
    pqos.transport().user_transports.push_back(udp);
    pqos.transport().use_builtin_transports = false;
    DomainParticipant* participant =
        DomainParticipantFactory::get_instance()->create_participant(domain, pqos);
    if (participant == nullptr) {
        std::fprintf(stderr, "no participant\n");
        return 2;
    }
    Subscriber* subscriber = participant->create_subscriber(SUBSCRIBER_QOS_DEFAULT);

    struct Wanted {
        std::string topic;
        DataReader* reader;
        bool got;
    };
    std::vector<Wanted> wanted;
    for (int i = 3; i < argc; ++i) {
        std::string arg = argv[i];
        auto eq = arg.find('=');
        if (eq == std::string::npos) {
            std::fprintf(stderr, "TOPIC=TYPE, not %s\n", argv[i]);
            return 2;
        }
        std::string topic_name = arg.substr(0, eq);
        std::string type_name = arg.substr(eq + 1);
        TypeSupport type(new RawType(type_name));
        type.register_type(participant);
        Topic* topic = participant->create_topic(topic_name, type_name, TOPIC_QOS_DEFAULT);
        if (topic == nullptr) {
            std::fprintf(stderr, "no topic %s\n", topic_name.c_str());
            return 2;
        }
        DataReaderQos rqos = DATAREADER_QOS_DEFAULT;
        rqos.reliability().kind = RELIABLE_RELIABILITY_QOS;
        rqos.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
        rqos.history().kind = KEEP_LAST_HISTORY_QOS;
        rqos.history().depth = 1;
        DataReader* reader = subscriber->create_datareader(topic, rqos);
        if (reader == nullptr) {
            std::fprintf(stderr, "no reader for %s\n", topic_name.c_str());
            return 2;
        }
        wanted.push_back({topic_name, reader, false});
    }

    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    size_t received = 0;
    while (received < wanted.size() && std::chrono::steady_clock::now() < deadline) {
        for (auto& w : wanted) {
            if (w.got) {
                continue;
            }
            RawSample sample;
            SampleInfo info;
            if (w.reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK &&
                info.valid_data) {
                std::printf("%s %s\n", w.topic.c_str(), hex(sample.bytes).c_str());
                std::fflush(stdout);
                w.got = true;
                ++received;
            }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    int status = 0;
    for (auto& w : wanted) {
        if (!w.got) {
            std::fprintf(stderr, "nothing on %s within %.1f s\n", w.topic.c_str(), timeout_s);
            status = 1;
        }
    }
    participant->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(participant);
    return status;
}
